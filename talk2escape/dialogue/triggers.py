"""Intervention triggers: when does the robot decide it is lost and ask for help?

Two public pure functions implement the paper's kinematic conditions over the history so far
(the last element is "now", index t):

* :func:`repeat_trigger` -- C_rep(t) = 1[ |{tau in [0, t] : ||p_tau - p_t||_xy < r}| >= n ]
  (tau = t counts itself, so n = 3 means "two earlier visits within r of here").
* :func:`deviation_trigger` -- with d_bar(t, k) = (1/k) sum_{i=0}^{k-1} d_{t-i},
  C_away(t) = 1[ d_bar(t, k) > d_bar(t-k, k) ], False until both windows exist (2k distances).

On top of them sit small trigger plugins chosen by name (``none``, ``repeat``, ``deviation``,
``hybrid``, ``periodic``, ``human``) with one interface,
``decide(step_index, positions, goal_distances) -> TriggerDecision``, and a
:class:`DialogueMonitor` that accumulates the history step by step and counts firings.

The goal distances are ground-truth knowledge handed in by the episode runner (the paper's
oracle setting) as plain numbers; nothing here knows about worlds or simulators.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence, runtime_checkable

import numpy as np

TRIGGER_NAMES = ("none", "repeat", "deviation", "hybrid", "periodic", "human")


# ---------------------------------------------------------------------------------------------
# pure conditions
# ---------------------------------------------------------------------------------------------
def _xy(positions: Any) -> np.ndarray:
    """(N, 2) float array of the x, y columns; accepts (N, 2), (N, 3) or an empty sequence."""
    arr = np.asarray(positions, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim == 1:  # a single position
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise ValueError(f"positions must be (N, 2) or (N, 3), got shape {arr.shape}")
    return arr[:, :2]


def repeat_count(positions: Any, r: float = 0.5) -> int:
    """How many poses p_tau, tau in [0, t], lie strictly within ``r`` of p_t on the xy plane.

    The current pose counts itself, so the result is >= 1 for a non-empty history (0 if empty).
    """
    xy = _xy(positions)
    if len(xy) == 0:
        return 0
    d = np.linalg.norm(xy - xy[-1], axis=1)
    return int(np.count_nonzero(d < r))


def repeat_trigger(positions: Any, r: float = 0.5, n: int = 3) -> bool:
    """C_rep(t): the current xy position has been visited (strictly within ``r``) at least ``n`` times.

    ``positions`` is the history p_0 .. p_t as (N, 2) or (N, 3) (only x, y are used); the last row
    is now. An empty history never fires.
    """
    return repeat_count(positions, r) >= n


def deviation_means(goal_distances: Sequence[float], k: int = 2) -> tuple[float, float] | None:
    """(d_bar(t-k, k), d_bar(t, k)): the mean of the k distances before the last k, and of the last k.

    ``None`` while fewer than 2k distances exist (the earlier window does not exist yet).
    """
    if k < 1:
        raise ValueError("k must be >= 1")
    d = np.asarray(goal_distances, dtype=float).ravel()
    if len(d) < 2 * k:
        return None
    now = float(d[-k:].mean())
    before = float(d[-2 * k : -k].mean())
    return before, now


def deviation_trigger(goal_distances: Sequence[float], k: int = 2) -> bool:
    """C_away(t): the mean goal distance of the last ``k`` steps exceeds that of the ``k`` before them.

    ``goal_distances`` is d_0 .. d_t (last = now). False until 2k distances exist; equal means do
    not fire (strict >).
    """
    means = deviation_means(goal_distances, k)
    return means is not None and means[1] > means[0]


# ---------------------------------------------------------------------------------------------
# plugins
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TriggerDecision:
    """What a trigger decided at one reasoning step.

    ``kind`` names the condition behind the decision: for a firing ``hybrid`` trigger it is the
    condition that actually fired (``repeat`` or ``deviation``; ``repeat`` when both did, with both
    in the reason), so the translator can name the failure mode. ``trigger`` is the plugin's name.
    ``reason`` is a human-readable explanation for transcripts, also when the trigger does not fire.
    ``latency_s`` is wall time spent deciding (only the human trigger spends any), to be charged in
    simulated time by the caller.
    """

    fire: bool
    reason: str
    kind: str
    trigger: str = ""
    latency_s: float = 0.0


@runtime_checkable
class Trigger(Protocol):
    name: str

    def decide(
        self, step_index: int, positions: Any, goal_distances: Sequence[float]
    ) -> TriggerDecision: ...


def _m(x: float) -> str:
    return f"{x:.1f}"


class NoTrigger:
    """Baseline: never intervene."""

    name = "none"

    def decide(self, step_index: int, positions: Any, goal_distances: Sequence[float]) -> TriggerDecision:
        return TriggerDecision(False, "dialogue disabled", "none", self.name)


class RepeatTrigger:
    """C_rep with radius ``r`` (m) and visit count ``n``."""

    name = "repeat"

    def __init__(self, r: float = 0.5, n: int = 3):
        if r <= 0 or n < 1:
            raise ValueError("repeat trigger needs r > 0 and n >= 1")
        self.r, self.n = float(r), int(n)

    def decide(self, step_index: int, positions: Any, goal_distances: Sequence[float]) -> TriggerDecision:
        c = repeat_count(positions, self.r)
        fire = c >= self.n
        times = "time" if c == 1 else "times"
        reason = f"visited within {self.r:g} m of here {c} {times}"
        if not fire:
            reason += f" (fires at {self.n})"
        return TriggerDecision(fire, reason, "repeat", self.name)


class DeviationTrigger:
    """C_away with window ``k`` over the ground-truth goal distances handed in by the runner."""

    name = "deviation"

    def __init__(self, k: int = 2):
        if k < 1:
            raise ValueError("deviation window k must be >= 1")
        self.k = int(k)

    def decide(self, step_index: int, positions: Any, goal_distances: Sequence[float]) -> TriggerDecision:
        means = deviation_means(goal_distances, self.k)
        if means is None:
            have = len(np.asarray(goal_distances, dtype=float).ravel())
            return TriggerDecision(
                False, f"need {2 * self.k} goal distances to compare, have {have}", "deviation", self.name
            )
        before, now = means
        if now > before:
            reason = f"mean goal distance rose from {_m(before)} to {_m(now)} m"
        elif now < before:
            reason = f"mean goal distance fell from {_m(before)} to {_m(now)} m"
        else:
            reason = f"mean goal distance unchanged at {_m(now)} m"
        return TriggerDecision(now > before, reason, "deviation", self.name)


class HybridTrigger:
    """C_both = C_rep or C_away."""

    name = "hybrid"

    def __init__(self, r: float = 0.5, n: int = 3, k: int = 2):
        self.repeat = RepeatTrigger(r, n)
        self.deviation = DeviationTrigger(k)

    def decide(self, step_index: int, positions: Any, goal_distances: Sequence[float]) -> TriggerDecision:
        rep = self.repeat.decide(step_index, positions, goal_distances)
        dev = self.deviation.decide(step_index, positions, goal_distances)
        if rep.fire and dev.fire:
            return TriggerDecision(True, f"{rep.reason}; {dev.reason}", "repeat", self.name)
        if rep.fire:
            return TriggerDecision(True, rep.reason, "repeat", self.name)
        if dev.fire:
            return TriggerDecision(True, dev.reason, "deviation", self.name)
        return TriggerDecision(False, f"{rep.reason}; {dev.reason}", "hybrid", self.name)


class PeriodicTrigger:
    """Scheduled guidance every ``every`` reasoning steps.

    ``step_index`` is the 0-based index t of the reasoning step (the same t as p_t, so at step t the
    history holds t + 1 poses). It fires at t = every, 2 * every, ... (t = 5, 10, 15, ... for
    k_per = 5): never at the very first step t = 0, and then once per ``every`` completed steps.
    """

    name = "periodic"

    def __init__(self, every: int = 5):
        if every < 1:
            raise ValueError("periodic trigger needs every >= 1")
        self.every = int(every)

    def decide(self, step_index: int, positions: Any, goal_distances: Sequence[float]) -> TriggerDecision:
        fire = step_index > 0 and step_index % self.every == 0
        if fire:
            reason = f"scheduled check-in at step {step_index} (every {self.every} steps)"
        else:
            nxt = (step_index // self.every + 1) * self.every
            reason = f"next scheduled check-in at step {nxt}"
        return TriggerDecision(fire, reason, "periodic", self.name)


# A poll returns True/False, (fire, latency_s) or (fire, latency_s, reason); see talk2escape.dialogue.human.HumanChannel
# and talk2escape.dialogue.supervisor.SupervisorDesk.
HumanPoll = Callable[[int], "bool | tuple[bool, float] | tuple[bool, float, str]"]


class HumanTrigger:
    """A person decides at every reasoning step (HITL protocol): ``poll(step_index)`` asks them.

    The default poll is :meth:`talk2escape.dialogue.human.HumanChannel.poll_intervene` on the
    terminal; inject another callable (a web console, a script, a test) with ``poll``.
    """

    name = "human"

    def __init__(self, poll: HumanPoll | None = None, timeout_s: float = 3.0):
        if poll is None:
            from talk2escape.dialogue.human import HumanChannel

            poll = HumanChannel(intervene_timeout_s=timeout_s).poll_intervene
        self.poll = poll

    def decide(self, step_index: int, positions: Any, goal_distances: Sequence[float]) -> TriggerDecision:
        out = self.poll(step_index)
        fire, latency, *said = (out if isinstance(out, tuple) else (out, 0.0))
        fire = bool(fire)
        reason = "the human supervisor asked to intervene" if fire else "the human supervisor did not intervene"
        if said and said[0]:  # a console says why (a Halt pressed during step k)
            reason = str(said[0])
        return TriggerDecision(fire, reason, "human", self.name, float(latency))


def make_trigger(cfg: Any = None, *, human_poll: HumanPoll | None = None) -> Trigger:
    """Build the trigger named by a config.

    ``cfg`` may be a trigger name (``"deviation"``), a :class:`~talk2escape.config.DialogueConfig`,
    a :class:`~talk2escape.config.RunConfig` (its ``dialogue`` section is used) or ``None``
    (defaults). ``human_poll`` replaces the terminal for the ``human`` trigger.
    """
    if cfg is None:
        from talk2escape.config import DialogueConfig

        cfg = DialogueConfig()
    if isinstance(cfg, str):
        from talk2escape.config import DialogueConfig

        cfg = DialogueConfig(trigger=cfg)
    cfg = getattr(cfg, "dialogue", cfg)
    name = cfg.trigger
    if name == "none":
        return NoTrigger()
    if name == "repeat":
        return RepeatTrigger(cfg.repeat_radius, cfg.repeat_count)
    if name == "deviation":
        return DeviationTrigger(cfg.deviation_window)
    if name == "hybrid":
        return HybridTrigger(cfg.repeat_radius, cfg.repeat_count, cfg.deviation_window)
    if name == "periodic":
        return PeriodicTrigger(cfg.periodic_every)
    if name == "human":
        return HumanTrigger(human_poll, timeout_s=cfg.human_poll_timeout_s)
    raise ValueError(f"unknown trigger {name!r} (choose from {', '.join(TRIGGER_NAMES)})")


# ---------------------------------------------------------------------------------------------
# monitor
# ---------------------------------------------------------------------------------------------
@dataclass
class DialogueMonitor:
    """Accumulates p_t and d_t over reasoning steps and asks the trigger at each one.

    Call :meth:`observe` once per reasoning step with the pose that feeds the monitor (fused
    estimate or ground truth, per ``DialogueConfig.pose_source``; the caller chooses) and the
    ground-truth goal distance. ``count`` and ``rate`` are the paper's Count and Rate (fired steps,
    and fired steps / reasoning steps).
    """

    trigger: Trigger
    # the windows of the repeat and deviation triggers start again at each question (the periodic one counts
    # steps, the human one asks a person: both see the whole episode)
    since_question: bool = False
    positions: list[tuple[float, float]] = field(default_factory=list)
    goal_distances: list[float] = field(default_factory=list)
    decisions: list[TriggerDecision] = field(default_factory=list)
    fired_steps: list[int] = field(default_factory=list)

    def observe(self, position: Sequence[float], goal_distance: float | None = None) -> TriggerDecision:
        step = len(self.positions)
        p = np.asarray(position, dtype=float).ravel()
        self.positions.append((float(p[0]), float(p[1])))
        if goal_distance is not None:
            if not math.isfinite(goal_distance):
                raise ValueError("goal distance must be finite")
            self.goal_distances.append(float(goal_distance))
        since = self.fired_steps[-1] if self.since_question and self.fired_steps else 0
        if getattr(self.trigger, "name", "") in ("periodic", "human"):
            since = 0
        decision = self.trigger.decide(step, self.positions[since:], self.goal_distances[since:])
        self.decisions.append(decision)
        if decision.fire:
            self.fired_steps.append(step)
        return decision

    @property
    def steps(self) -> int:
        return len(self.decisions)

    @property
    def count(self) -> int:
        return len(self.fired_steps)

    @property
    def rate(self) -> float:
        return self.count / self.steps if self.steps else 0.0
