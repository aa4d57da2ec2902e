"""Gait scheduling, Raibert footholds and swing-foot trajectories (all legs in Unitree order FR, FL, RR, RL).

* :class:`GaitScheduler`: a phase clock with per-leg offsets and a duty factor. ``stand`` keeps every
  foot down; ``trot`` moves the diagonal pairs (FR+RL, FL+RR) half a period apart. Switching to
  ``stand`` waits for the next touchdown of a pair so that no foot is left in the air.
* :func:`swing_reference`: minimum-jerk in x/y, two minimum-jerk halves in z (up to the step height,
  back down to the ground), with the analytic velocity for the feed-forward term (the 500 Hz loop runs
  its one-leg form in control/kernels.py). Raibert footholds are computed in ``LocomotionController._update_footholds`` (hip position at
  touchdown + ``T_stance / 2 * v_des`` + ``k (v - v_des)`` + ``h / g * (v x omega)``).
"""

from __future__ import annotations


import numpy as np

from talk2escape.control.kernels import gait_phases
from talk2escape.robot import go2

GAITS = {
    # name: (offsets per leg FR, FL, RR, RL, duty factor)
    "stand": (np.zeros(4), 1.0),
    "trot": (np.array([0.0, 0.5, 0.5, 0.0]), 0.5),
}

NOMINAL_FOOT_XY = np.array([
    [go2.HIP_OFFSETS[leg][0], go2.HIP_OFFSETS[leg][1] + (go2.THIGH_OFFSET if leg.endswith("L") else -go2.THIGH_OFFSET)]
    for leg in go2.UNITREE_LEGS
])  # (4, 2): under the thigh joint, base frame


def min_jerk(s):
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 and its derivative, s clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2


class GaitScheduler:
    def __init__(self, period: float = 0.4, gait: str = "stand"):
        self.period = float(period)
        self.phase = 0.0  # master phase in [0, 1)
        self.name = "stand"
        self.offsets, self.duty = GAITS["stand"]
        self._pending: str | None = None
        self._prev_contact = np.ones(4, bool)
        self._refresh()
        self.set_gait(gait)

    @property
    def swing_time(self) -> float:
        return (1.0 - self.duty) * self.period

    @property
    def stance_time(self) -> float:
        return self.duty * self.period if self.duty < 1.0 else 0.5 * self.period

    def set_gait(self, name: str) -> None:
        if name not in GAITS:
            raise ValueError(f"unknown gait {name!r} (known: {', '.join(GAITS)})")
        if name == self.name:
            self._pending = None
            return
        if name == "stand" and self.name != "stand":
            self._pending = "stand"  # switch at the next touchdown
            return
        self.offsets, self.duty = GAITS[name]
        self.name = name
        self._pending = None
        # start with the first pair just lifting off (its leg phase = duty)
        self.phase = self.duty % 1.0
        self._refresh()

    def leg_phases(self, phase: float | None = None) -> np.ndarray:
        p = self.phase if phase is None else phase
        return (p + self.offsets) % 1.0

    def _refresh(self) -> None:
        if self.duty >= 1.0:
            self._contact = np.ones(4, bool)
            self._stance_s = np.ones(4)
            self._swing_s = np.zeros(4)
            return
        # fresh arrays every tick: callers keep the last ones (the controller's previous contact flags)
        self._contact, self._stance_s, self._swing_s = np.empty(4, bool), np.empty(4), np.empty(4)
        gait_phases(self.phase, self.offsets, self.duty, self._contact, self._stance_s, self._swing_s)

    def contact(self, phase: float | None = None) -> np.ndarray:
        """(4,) planned stance flags now (or at master ``phase``)."""
        if phase is None:
            return self._contact
        if self.duty >= 1.0:
            return np.ones(4, bool)
        return self.leg_phases(phase) < self.duty

    def swing_progress(self) -> np.ndarray:
        """(4,) progress through swing in [0, 1] (0 for stance legs)."""
        return self._swing_s

    def stance_progress(self) -> np.ndarray:
        """(4,) progress through stance in [0, 1] (1 while standing, 0 for swing legs)."""
        return self._stance_s

    def advance(self, dt: float) -> np.ndarray:
        """Advance the clock; returns (4,) bool of legs that touched down this step."""
        if self.duty >= 1.0:
            self._prev_contact = np.ones(4, bool)
            self._refresh()
            return np.zeros(4, bool)
        self.phase = (self.phase + dt / self.period) % 1.0
        prev = self._prev_contact
        self._refresh()
        touchdown = self._contact & ~prev
        self._prev_contact = self._contact
        if self._pending == "stand" and touchdown.any():
            self.offsets, self.duty = GAITS["stand"]
            self.name = "stand"
            self._pending = None
            self._prev_contact = np.ones(4, bool)
            self._refresh()
        return touchdown

    def schedule(self, horizon: int, dt: float) -> np.ndarray:
        """(horizon, 4) planned stance flags at t + k dt, k = 0 .. horizon-1."""
        if self.duty >= 1.0:
            return np.ones((horizon, 4), bool)
        phases = self.phase + np.arange(horizon)[:, None] * dt / self.period
        return ((phases + self.offsets[None, :]) % 1.0) < self.duty


def swing_reference(start: np.ndarray, target: np.ndarray, s: np.ndarray, duration: float,
                    height: float) -> tuple[np.ndarray, np.ndarray]:
    """Swing position and velocity (world) for legs: start, target (L, 3), progress s (L,) over ``duration``."""
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    b = s ** 3 * (10 - 15 * s + 6 * s * s)
    db = 30 * s * s * (1 - s) ** 2
    d = target - start
    p = start + d * b[:, None]
    v = d * (db / duration)[:, None]
    apex = np.maximum(start[:, 2], target[:, 2]) + height
    up = s < 0.5
    u = np.where(up, 2 * s, 2 * s - 1)
    bz = u ** 3 * (10 - 15 * u + 6 * u * u)
    dbz = 30 * u * u * (1 - u) ** 2 * 2 / duration
    z0 = np.where(up, start[:, 2], apex)
    z1 = np.where(up, apex, target[:, 2])
    p[:, 2] = z0 + (z1 - z0) * bz
    v[:, 2] = (z1 - z0) * dbz
    return p, v
