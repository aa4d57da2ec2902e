"""Wall-time accounting by component, for benchmarks: exclusive ("self") time per section.

Sections nest (an MLLM call ticks the control loop while it waits; a control tick renders an odometry
frame): time spent in an inner section is charged to the inner one only, so the per-component times
add up to the wall time they cover. Only the thread that created the timer is timed (the MLLM worker
thread runs concurrently and is charged to whatever the main thread waits in).

Instrumentation wraps bound methods of live objects (:meth:`SectionTimer.wrap`), so the timed code
itself carries no timing calls.
"""

from __future__ import annotations

import functools
import threading
import time
from typing import Any, Callable


class SectionTimer:
    """Wall time (``perf_counter``) per section and, with ``cpu``, CPU time of the whole process
    (``process_time``: on a shared machine the CPU figures are the ones that do not depend on what else
    runs). ``process_time`` is a system call of ~3 us here, against ~0.1 us for ``perf_counter``; at
    five sections per 500 Hz tick it slowed the timed episode by a few per cent, so it is opt-in."""

    def __init__(self, cpu: bool = False) -> None:
        self.cpu = cpu
        self.totals: dict[str, float] = {}
        self.cpu_totals: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._stack: list[list[Any]] = []  # [name, wall start, cpu start, child wall, child cpu]
        self._thread = threading.get_ident()

    def _enter(self, name: str) -> None:
        self._stack.append([name, time.perf_counter(), time.process_time() if self.cpu else 0.0, 0.0, 0.0])

    def _exit(self) -> None:
        name, t0, c0, child, child_cpu = self._stack.pop()
        elapsed = time.perf_counter() - t0
        cpu = time.process_time() - c0 if self.cpu else 0.0
        self.totals[name] = self.totals.get(name, 0.0) + elapsed - child
        self.cpu_totals[name] = self.cpu_totals.get(name, 0.0) + cpu - child_cpu
        self.calls[name] = self.calls.get(name, 0) + 1
        if self._stack:
            self._stack[-1][3] += elapsed
            self._stack[-1][4] += cpu

    def wrap(self, obj: Any, method: str, name: str | Callable[[], str]) -> None:
        """Replace ``obj.method`` by a timed version charging section ``name`` (or ``name()``)."""
        inner = getattr(obj, method)
        thread, get_ident = self._thread, threading.get_ident
        enter, leave = self._enter, self._exit
        pick = name if callable(name) else None  # a fixed name is not looked up per call (500 Hz sections)

        @functools.wraps(inner)
        def timed(*args, **kwargs):
            if get_ident() != thread:
                return inner(*args, **kwargs)
            enter(pick() if pick is not None else name)
            try:
                return inner(*args, **kwargs)
            finally:
                leave()

        setattr(obj, method, timed)

    def report(self, wall_s: float, digits: int = 3, cpu: bool = False) -> dict:
        """Seconds per section (wall, or CPU with ``cpu``), plus ``other``: the untimed rest of ``wall_s``."""
        totals = self.cpu_totals if cpu else self.totals
        out = {k: round(v, digits) for k, v in sorted(totals.items(), key=lambda kv: -kv[1])}
        out["other"] = round(max(wall_s - sum(totals.values()), 0.0), digits)
        return out
