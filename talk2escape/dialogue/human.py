"""The human channel at a terminal: a person answers the robot's question, or decides to intervene.

:class:`HumanChannel` prints a question (and the paths of the four view images, if given) and waits
for one line on its input with a timeout. It ``select``s on the input's file descriptor and reads it
unbuffered, so the timeout works the same whether the input is a TTY or a pipe; lines that arrive
together (a scripted pipe) are kept for the following calls. No answer within the timeout, an empty
line, or end of input give ``text=None`` and a note on the output saying so. The wall latency of each
answer is returned so the caller can charge it in simulated time.

``poll_intervene`` is the per-step "Intervene? [y/N]" poll of the HITL protocol (the paper's
real-robot section): the supervisor is polled at every reasoning step but should answer "y" only when
they see a predefined failure (looping, moving away from the goal, stuck).

Input and output streams and the clock are injectable, for tests and for other consoles. An input
without a file descriptor (``io.StringIO``) is read with ``readline`` and cannot time out.
"""

from __future__ import annotations

import io
import os
import select
import sys
import time
from dataclasses import dataclass
from typing import Callable, Literal, Sequence, TextIO

Status = Literal["answered", "timeout", "eof", "empty"]

INTERVENE_PROMPT = (
    "Intervene? Only if the robot is looping, moving away from the goal or stuck. [y/N] "
)


@dataclass(frozen=True)
class HumanAnswer:
    text: str | None  # the answer, stripped; None when there is none
    latency_s: float  # wall seconds from asking to the answer (or to giving up)
    status: Status

    @property
    def answered(self) -> bool:
        return self.text is not None


class HumanChannel:
    def __init__(
        self,
        stdin: TextIO | io.IOBase | None = None,
        stdout: TextIO | None = None,
        timeout_s: float = 60.0,
        intervene_timeout_s: float = 3.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        self._stdin = stdin
        self._stdout = stdout
        self.timeout_s = float(timeout_s)
        self.intervene_timeout_s = float(intervene_timeout_s)
        self.clock = clock
        self._buf = b""
        self._eof = False

    # streams are looked up when used, so a default channel follows sys.stdin/sys.stdout swaps
    @property
    def stdin(self):
        return self._stdin if self._stdin is not None else sys.stdin

    @property
    def stdout(self) -> TextIO:
        return self._stdout if self._stdout is not None else sys.stdout

    def _say(self, text: str, end: str = "\n") -> None:
        out = self.stdout
        out.write(text + end)
        out.flush()

    def _fileno(self) -> int | None:
        try:
            return self.stdin.fileno()
        except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
            return None

    def read_line(self, timeout_s: float) -> tuple[str | None, Status]:
        """One line of input within ``timeout_s`` seconds: (text, status). ``text`` is stripped."""
        fd = self._fileno()
        if fd is None:  # no descriptor to select on: plain (blocking) readline
            line = self.stdin.readline()
            if line == "":
                return None, "eof"
            return line.strip(), "answered"
        deadline = self.clock() + timeout_s
        while True:
            if b"\n" in self._buf:
                line, self._buf = self._buf.split(b"\n", 1)
                return line.decode("utf-8", "replace").strip(), "answered"
            if self._eof:
                if self._buf:
                    line, self._buf = self._buf, b""
                    return line.decode("utf-8", "replace").strip(), "answered"
                return None, "eof"
            remaining = deadline - self.clock()
            if remaining <= 0:
                return None, "timeout"
            ready, _, _ = select.select([fd], [], [], remaining)
            if not ready:
                return None, "timeout"
            chunk = os.read(fd, 4096)
            if chunk:
                self._buf += chunk
            else:
                self._eof = True

    def ask(self, question: str, image_paths: Sequence[str] | None = None,
            timeout_s: float | None = None) -> HumanAnswer:
        """Put the robot's question to the person and wait for their answer."""
        timeout = self.timeout_s if timeout_s is None else float(timeout_s)
        t0 = self.clock()
        self._say(f"\nRobot asks: {question}")
        for path in image_paths or ():
            self._say(f"  view: {path}")
        self._say(f"Your hint ({timeout:g} s, empty line for none): ", end="")
        text, status = self.read_line(timeout)
        latency = self.clock() - t0
        if status == "timeout":
            self._say(f"\n(no answer within {timeout:g} s; continuing without a hint)")
        elif status == "eof":
            self._say("\n(input closed; continuing without a hint)")
        elif not text:
            self._say("(empty answer; continuing without a hint)")
            return HumanAnswer(None, latency, "empty")
        return HumanAnswer(text, latency, status)

    def poll_intervene(self, step_index: int, timeout_s: float | None = None,
                       image_paths: Sequence[str] | None = None) -> tuple[bool, float]:
        """Ask "Intervene? [y/N]" for one reasoning step: (intervene, wall latency). Default No."""
        timeout = self.intervene_timeout_s if timeout_s is None else float(timeout_s)
        t0 = self.clock()
        for path in image_paths or ():
            self._say(f"  view: {path}")
        self._say(f"[step {step_index}] {INTERVENE_PROMPT}", end="")
        text, status = self.read_line(timeout)
        latency = self.clock() - t0
        if status != "answered":
            self._say("")  # end the prompt line; timeout or EOF means no
        yes = bool(text) and text.strip().lower() in ("y", "yes", "yeah", "yep", "1", "true")
        return yes, latency


def ask_human(question: str, image_paths: Sequence[str] | None = None, timeout_s: float = 60.0,
              stdin=None, stdout=None) -> HumanAnswer:
    """One-off question on a fresh channel (use one :class:`HumanChannel` for a whole episode when the
    input is a scripted pipe, so lines read ahead are not lost)."""
    return HumanChannel(stdin, stdout, timeout_s=timeout_s).ask(question, image_paths)


def ask_intervene(step_index: int, timeout_s: float = 3.0, stdin=None, stdout=None) -> tuple[bool, float]:
    """One-off "Intervene? [y/N]" poll on a fresh channel."""
    return HumanChannel(stdin, stdout, intervene_timeout_s=timeout_s).poll_intervene(step_index)
