"""Slip detection and reaction from what the Go2 hardware has.

Signals, per planned stance foot that is loaded and past the touchdown transient
(``slip_min_stance_phase``):

* **foot speed over the ground**: ``v_prior + R (J dq + omega x r)``, the foot's world velocity from
  leg kinematics with the estimator's IMU-propagated base velocity (before the leg measurements pull
  it toward the feet, see ``KalmanEstimator.foot_vel_world``). A gripping foot reads a few cm/s; a
  slipping one tens of cm/s within 10-20 ms of the slip's onset.
* **contact force against the plan**: a foot that the MPC loads (planned normal force above
  ``slip_min_planned_fz``) but whose foot sensor reads less than ``slip_force_ratio`` of it is not
  bearing its share (sliding off); together with half the speed threshold it counts as slipping.

A foot that meets either test for ``slip_confirm_ticks`` ticks in a row slips. The reaction:

* the MPC friction coefficient of every foot drops to ``slip_mu`` at once (a slippery patch is soon
  under all feet), held for ``slip_hold_s`` after the last slip, then ramps back to the nominal
  ``mu`` at ``slip_mu_recover_rate`` per second (a new slip drops it again);
* the commanded speed and yaw rate are scaled by ``slip_speed_scale`` / ``slip_yaw_scale`` right
  after a slip, relaxing back with ``slip_slow_tau``;
* :attr:`SlipMonitor.slipping` (``LocomotionController.slipping``) stays raised from the first slip
  until ``slip_hold_s`` after the last one: the tracker reads it and slows down on that stretch.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from talk2escape.config import LocomotionConfig


@njit(cache=True)
def slip_candidates(foot_vel_world, stance, phase, planned_fz, foot_force, min_phase, min_fz, ratio, fast,
                    confirm_ticks, count, speed, feet):
    """Per foot (500 Hz, compiled): the speed over the ground into ``speed``; a stance foot past
    ``min_phase`` that is faster than ``fast``, or loaded by the plan (> ``min_fz``) but bearing less
    than ``ratio`` of it while faster than half of ``fast``, counts a tick in ``count``; ``feet``: the
    feet with ``confirm_ticks`` such ticks in a row."""
    for i in range(4):
        v = math.hypot(foot_vel_world[i, 0], foot_vel_world[i, 1])
        speed[i] = v
        fz = planned_fz[i]
        cand = stance[i] and phase[i] >= min_phase and (
            v > fast or (fz > min_fz and foot_force[i] < ratio * fz and v > 0.5 * fast))
        count[i] = count[i] + 1 if cand else 0
        feet[i] = count[i] >= confirm_ticks


class SlipMonitor:
    def __init__(self, cfg: LocomotionConfig, dt: float):
        self.cfg = cfg
        self.dt = float(dt)
        self.nominal_mu = float(cfg.mu)
        self.mu_feet = np.full(4, self.nominal_mu)  # what the MPC uses now
        self.feet = np.zeros(4, bool)  # confirmed slipping feet this tick
        self.level = 0.0  # 1 right after a slip, decays with slip_slow_tau
        self.events = 0  # slip onsets (no slip in the previous tick -> a slip)
        self.detections = 0  # ticks with at least one slipping foot
        self.last_slip_t = -math.inf
        self.foot_speed = np.zeros(4)
        self._count = np.zeros(4, np.int64)  # ticks in a row each foot has met a slip test
        self._decay = math.exp(-self.dt / max(cfg.slip_slow_tau, 1e-6))

    def reset(self) -> None:
        self.mu_feet[:] = self.nominal_mu
        self.feet[:] = False
        self.level = 0.0
        self.last_slip_t = -math.inf
        self._count[:] = 0

    @property
    def slipping(self) -> bool:
        """Raised from a slip until ``slip_hold_s`` after the last one (the tracker slows down meanwhile)."""
        return self.t_since_slip <= self.cfg.slip_hold_s

    @property
    def t_since_slip(self) -> float:
        return self._t - self.last_slip_t if hasattr(self, "_t") else math.inf

    @property
    def speed_scale(self) -> float:
        return 1.0 - (1.0 - self.cfg.slip_speed_scale) * self.level

    @property
    def yaw_scale(self) -> float:
        return 1.0 - (1.0 - self.cfg.slip_yaw_scale) * self.level

    def update(self, t: float, foot_vel_world: np.ndarray, stance: np.ndarray, stance_phase: np.ndarray,
               planned_fz: np.ndarray, foot_force: np.ndarray) -> np.ndarray:
        """One tick; ``stance`` (4,) bool: planned stance, loaded and measured in contact. Returns the slipping feet."""
        c = self.cfg
        self._t = float(t)
        if not c.slip_detect:
            self.feet[:] = False
            return self.feet
        speed = np.empty(4)
        feet = np.zeros(4, bool)
        slip_candidates(np.asarray(foot_vel_world, float), np.asarray(stance, bool), np.asarray(stance_phase, float),
                        np.asarray(planned_fz, float), np.asarray(foot_force, float), c.slip_min_stance_phase,
                        c.slip_min_planned_fz, c.slip_force_ratio, c.slip_speed, c.slip_confirm_ticks, self._count,
                        speed, feet)
        self.foot_speed = speed
        was = self.feet.any()
        self.feet = feet
        if feet.any():
            self.detections += 1
            if not was:
                self.events += 1
            self.last_slip_t = self._t
            self.level = 1.0
            np.minimum(self.mu_feet, c.slip_mu, out=self.mu_feet)
        else:
            self.level *= self._decay
            if self._t - self.last_slip_t > c.slip_hold_s:
                np.minimum(self.mu_feet + c.slip_mu_recover_rate * self.dt, self.nominal_mu, out=self.mu_feet)
        return self.feet

    def as_dict(self) -> dict:
        return {"slipping": self.slipping, "events": self.events, "detections": self.detections,
                "mu": [round(float(m), 3) for m in self.mu_feet], "speed_scale": round(self.speed_scale, 3)}
