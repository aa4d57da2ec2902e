"""``t2e bench fall-recovery``: seeded pushes that knock the trotting Go2 over; does it get up again?

Each trial: a fresh robot on an empty floor trots at ``vx = 0.3 m/s``; at ``PUSH_AT`` s a horizontal
push (force uniform in ``FORCE_RANGE`` N, direction uniform, for ``PUSH_DURATION`` s, seeded per trial)
hits the trunk through ``SimGo2.apply_perturbation``. The controller runs with ``fall_recovery`` on.
Ground truth decides what happened: a trial *fell* when the base went below 0.15 m or tilted past
0.8 rad; it *recovered* when, within ``TRIAL_S``, the controller is balancing again with the trunk at
least 0.22 m up and level (< 0.2 rad) for 0.5 s. ``time_to_stand_s`` runs from the ground-truth fall to
that moment (the robot is standing, not yet 0.5 s later). Pushes that did not knock it over are
listed and left out of the rate.
"""

from __future__ import annotations

import math
import time

import numpy as np

from talk2escape.tuning.testbed import FALL_ANGLE, FALL_HEIGHT, make_sim
from talk2escape.config import RunConfig
from talk2escape.control.locomotion import LocomotionController

PUSH_AT = 1.0
PUSH_DURATION = 0.2
FORCE_RANGE = (250.0, 450.0)
TRIAL_S = 14.0
STAND_HEIGHT = 0.22
STAND_TILT = 0.2
STAND_HOLD_S = 0.5


def run_trial(cfg: RunConfig, seed: int, trial: int, force: float | None = None,
              direction: float | None = None) -> dict:
    """One seeded trial (``force`` N / ``direction`` rad override the seeded draw)."""
    rng = np.random.default_rng([seed, trial])
    f_draw, d_draw = float(rng.uniform(*FORCE_RANGE)), float(rng.uniform(-math.pi, math.pi))
    force = f_draw if force is None else float(force)
    direction = d_draw if direction is None else float(direction)
    push = force * np.array([math.cos(direction), math.sin(direction), 0.0])
    sim = make_sim(cfg)
    ctrl = LocomotionController(cfg.locomotion, dt=sim.dt)
    ctrl.fall_recovery = True
    ctrl.set_command(0.3, 0.0, 0.0)
    fell_t = stand_t = None
    stand_since = None
    phases: list[str] = []
    for k in range(int(round(TRIAL_S / sim.dt))):
        t = k * sim.dt
        sim.apply_perturbation(push if PUSH_AT <= t < PUSH_AT + PUSH_DURATION else np.zeros(3))
        sim.write_command(ctrl.update(sim.read_state()))
        sim.step()
        gt = sim.ground_truth()
        tilt = max(abs(float(gt.rpy[0])), abs(float(gt.rpy[1])))
        if fell_t is None and (gt.pos[2] < FALL_HEIGHT or tilt > FALL_ANGLE):
            fell_t = sim.time
        if ctrl.recovery_phase and (not phases or phases[-1] != ctrl.recovery_phase):
            phases.append(ctrl.recovery_phase)
        if fell_t is not None:
            up = ctrl.mode == "balance" and gt.pos[2] > STAND_HEIGHT and tilt < STAND_TILT
            stand_since = (stand_since if stand_since is not None else sim.time) if up else None
            if stand_since is not None and sim.time - stand_since >= STAND_HOLD_S:
                stand_t = stand_since
                break
        elif t > PUSH_AT + 3.0:
            break  # the push did not knock it over
    return {"trial": trial, "force_N": round(force, 1), "direction_deg": round(math.degrees(direction), 1),
            "fell": fell_t is not None, "recovered": stand_t is not None,
            "time_to_stand_s": round(stand_t - fell_t, 3) if stand_t is not None and fell_t is not None else None,
            "controller_falls": ctrl.falls, "controller_recoveries": ctrl.recoveries,
            "recovery_failed": ctrl.recovery_failed, "final_mode": ctrl.mode,
            "roll_moves": sum(p.startswith("roll") for p in phases), "phases": phases}


def run_fall_recovery_bench(cfg: RunConfig, trials: int = 10, seed: int = 0, progress=None) -> dict:
    cfg = cfg.model_copy(deep=True)
    cfg.locomotion.fall_recovery = True
    t0 = time.perf_counter()
    rows = []
    for i in range(trials):
        rows.append(run_trial(cfg, seed, i))
        if progress is not None:
            progress(f"trial {i + 1}/{trials}: {rows[-1]}")
    fell = [r for r in rows if r["fell"]]
    rec = [r for r in fell if r["recovered"]]
    times = np.array([r["time_to_stand_s"] for r in rec]) if rec else np.zeros(0)
    return {
        "trials": trials, "seed": seed,
        "push": {"force_N": list(FORCE_RANGE), "duration_s": PUSH_DURATION, "at_s": PUSH_AT,
                 "direction": "uniform", "while": "trotting at vx 0.3 m/s"},
        "knocked_over": len(fell), "recovered": len(rec),
        "recovery_rate": round(len(rec) / len(fell), 3) if fell else None,
        "time_to_stand_s_p50": round(float(np.median(times)), 3) if len(times) else None,
        "time_to_stand_s_max": round(float(times.max()), 3) if len(times) else None,
        "within_5s": int(np.sum(times <= 5.0)),
        "estimator": cfg.locomotion.estimator,
        "list": rows,
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
