"""The human channel for a supervisor who is not at a terminal (the web console): a desk between the
Talk2Escape loop and whatever pages are open.

:class:`SupervisorDesk` has the two calls of :class:`~talk2escape.dialogue.human.HumanChannel` that the
loop uses -- :meth:`ask` (the robot's question; blocks until a page answers or the time is up) and
:meth:`poll_intervene` (the human trigger's per-step poll) -- plus what the pages call from their own
threads: :meth:`answer` (the first answer to an open question wins; later ones are told so) and
:meth:`halt` (the supervisor saw a slip or a deviation: the robot stops walking now and the next
decision point raises a human-triggered intervention). Every change is handed to ``on_event`` so a
console can broadcast it.

Nothing here knows about HTTP: it is plain threading, and the answer text is checked here (length,
control characters) so every front end gets the same rules.
"""

from __future__ import annotations

import itertools
import threading
import time
import unicodedata
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from talk2escape.dialogue.human import HumanAnswer

MAX_ANSWER_CHARS = 500  # a hint is a sentence or two; a page cannot push more than this into a prompt
MAX_VIEWED_STEPS = 1000  # the steps a supervisor looked back at, as logged with an answer

EventSink = Callable[[str, dict], None]  # (event type, payload) -> None; must not block


class AnswerRejected(ValueError):
    """An answer a page may not give (too long, no open question, already answered)."""


def clean_answer(text: Any, limit: int = MAX_ANSWER_CHARS) -> str:
    """The answer as it may enter a prompt: a string of at most ``limit`` characters, control
    characters removed (newlines become spaces), surrounding spaces stripped."""
    if not isinstance(text, str):
        raise AnswerRejected("the answer must be text")
    if len(text) > limit:
        raise AnswerRejected(f"the answer is {len(text)} characters long; at most {limit} are allowed")
    out = "".join(" " if ch in "\r\n\t" else ch for ch in text if ch in "\r\n\t" or unicodedata.category(ch)[0] != "C")
    return " ".join(out.split())


def clean_steps(steps: Any, limit: int = MAX_VIEWED_STEPS) -> list[int]:
    """The past steps a page says the supervisor looked at: sorted, unique, non-negative ints."""
    if not isinstance(steps, (list, tuple)):
        return []
    return sorted({int(s) for s in steps[:limit] if isinstance(s, int) and not isinstance(s, bool) and s >= 0})


@dataclass
class OpenQuestion:
    id: int
    step: int
    question: str
    asked_wall: float  # time.time() when it was put to the pages
    timeout_s: float
    answer: HumanAnswer | None = None
    answered_by: str | None = None
    done: threading.Event = field(default_factory=threading.Event)

    def public(self) -> dict:
        return {"id": self.id, "step": self.step, "question": self.question, "asked_at": self.asked_wall,
                "timeout_s": self.timeout_s}


class SupervisorDesk:
    """The web console's human channel (see the module doc). Thread-safe."""

    def __init__(self, timeout_s: float = 60.0, poll_window_s: float = 0.0,
                 clock: Callable[[], float] = time.monotonic, max_answer_chars: int = MAX_ANSWER_CHARS):
        self.timeout_s = float(timeout_s)
        self.poll_window_s = float(poll_window_s)  # s each step's poll waits for a Halt (0: just look)
        self.clock = clock
        self.max_answer_chars = int(max_answer_chars)
        self.on_event: EventSink = lambda kind, payload: None
        self._lock = threading.Lock()
        self._halt_pressed = threading.Event()
        self._ids = itertools.count(1)
        self.current: OpenQuestion | None = None
        self.closed: list[OpenQuestion] = []
        self.halts: list[dict] = []  # every Halt press: page, the step and phase the loop was in, wall time
        self._halt_pending: dict | None = None  # the press the next poll turns into an intervention
        self.step = -1  # the loop's current reasoning step and phase, for the halt log
        self.phase = "starting"

    # ---- the loop's side --------------------------------------------------------------------------
    def set_phase(self, step: int, phase: str) -> None:
        self.step, self.phase = step, phase

    def ask(self, question: str, image_paths: Sequence[str] | None = None,
            timeout_s: float | None = None) -> HumanAnswer:
        """Put the robot's question to every open page and wait for the first answer."""
        timeout = self.timeout_s if timeout_s is None else float(timeout_s)
        t0 = self.clock()
        with self._lock:
            q = OpenQuestion(next(self._ids), self.step, question, time.time(), timeout)
            self.current = q
            self.phase = "asking"
        self.on_event("question", q.public())
        q.done.wait(timeout)
        with self._lock:
            if q.answer is None:  # nobody answered in time: close it so late answers are refused
                q.answer = HumanAnswer(None, self.clock() - t0, "timeout")
                q.answered_by = None
                self.on_event("answered", {"id": q.id, "text": None, "status": "timeout", "by": None})
            self.current = None
            self.closed.append(q)
            self.phase = "walking"  # what the loop does next: the prompt, the model, the walk
        ans = q.answer
        return HumanAnswer(ans.text, self.clock() - t0, ans.status)

    def details(self) -> dict | None:
        """What the last closed question's answer carried beyond its text (for the transcript)."""
        with self._lock:
            q = self.closed[-1] if self.closed else None
            if q is None or q.answer is None:
                return None
            return {"console": {"question_id": q.id, "answered_by": q.answered_by,
                                "viewed_steps": list(getattr(q, "viewed_steps", []))}}

    def poll_intervene(self, step_index: int, timeout_s: float | None = None,
                       image_paths: Sequence[str] | None = None) -> tuple[bool, float, str]:
        """The human trigger's per-step poll: (intervene, wall latency, reason). A Halt pressed since the
        last poll is an intervention now; otherwise wait ``poll_window_s`` for one (0: don't wait)."""
        t0 = self.clock()
        window = self.poll_window_s if timeout_s is None else float(timeout_s)
        if window > 0 and not self._halt_pressed.is_set():
            self.on_event("poll", {"step": step_index, "window_s": window})
            self._halt_pressed.wait(window)
        with self._lock:
            press, self._halt_pending = self._halt_pending, None
            self._halt_pressed.clear()
        latency = self.clock() - t0
        if press is None:
            return False, latency, "the human supervisor did not intervene"
        press["intervention_step"] = step_index
        where = f"step {press['step']} ({press['phase']})" if press["step"] >= 0 else "the start"
        return True, latency, f"the human supervisor pressed Halt during {where}"

    def halted(self) -> bool:
        """True while a Halt waits for the next decision point (the walk checks it every tick)."""
        return self._halt_pending is not None

    # ---- the pages' side --------------------------------------------------------------------------
    def answer(self, question_id: Any, text: Any, viewed_steps: Any = (), page: str = "page") -> dict:
        """A page's answer: the first one to the open question wins. ``text`` empty or None: no hint."""
        hint = None if text is None else clean_answer(text, self.max_answer_chars)
        steps = clean_steps(viewed_steps)
        with self._lock:
            q = self.current
            if q is None or q.id != question_id:
                winner = next((c for c in self.closed if c.id == question_id), None)
                if winner is not None:
                    raise AnswerRejected(f"question {question_id} was already answered"
                                         + (f" by {winner.answered_by}" if winner.answered_by else " (timed out)"))
                raise AnswerRejected(f"no open question {question_id}")
            if q.answer is not None:
                raise AnswerRejected(f"question {question_id} was already answered by {q.answered_by}")
            q.answer = HumanAnswer(hint or None, 0.0, "answered" if hint else "empty")  # latency: ask() measures it
            q.answered_by = page
            q.viewed_steps = steps  # type: ignore[attr-defined]
            q.done.set()
        payload = {"id": q.id, "text": hint or None, "status": q.answer.status, "by": page, "viewed_steps": steps}
        self.on_event("answered", payload)
        return payload

    def halt(self, page: str = "page") -> dict:
        """The supervisor's Halt: the robot stops walking now, and the next decision point asks."""
        with self._lock:
            press = {"page": page, "step": self.step, "phase": self.phase, "wall": time.time()}
            self.halts.append(press)
            if self.current is not None:  # the robot holds and asks already: the answer is what it waits for
                press["note"] = "the robot was already holding and asking"
            elif self._halt_pending is None:
                self._halt_pending = press
                self._halt_pressed.set()
        self.on_event("halt", dict(press))
        return press
