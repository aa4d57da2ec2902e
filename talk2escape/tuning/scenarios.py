"""Scored locomotion and tracker scenarios: the yardstick of ``t2e tune``.

A scenario is data (``assets/tune/scenarios.yaml``): a command profile or a tracker task, plus
disturbances (pushes, floor friction, the bench's slip patches, a fault preset, an unannounced trunk
payload). :func:`run_scenario` simulates one scenario under one seed with the CPU controller users run,
records a :class:`Trajectory` from MuJoCo ground truth, and :func:`score_metrics` turns it into the
scenario's metrics; :func:`weighted_score` weighs them into one number (lower is better).

The seed draws everything random in a scenario: the command scale, the pushes (time inside the scored
part of the run, direction, force) and the run seed, from which the fault injector and the fault
preset's patch layout take theirs. Training and held-out seeds of a study are disjoint sets of these.

The simulation pieces (floor friction, slip patches, trunk payload, fall thresholds) are the ones of
``t2e bench locomotion`` (:mod:`talk2escape.tuning.testbed`); the tracker tasks are the go-to and
corridor routes of the goto and odometry benchmarks.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from talk2escape.tuning.testbed import FALL_ANGLE, FALL_HEIGHT, SETTLE_S, add_trunk_payload, make_sim
from talk2escape.config import RunConfig, read_yaml
from talk2escape.robot import go2
from talk2escape.sim.robot import CONTACT_THRESHOLD, SimGo2

SCENARIOS_FILE = Path(__file__).resolve().parents[1] / "assets" / "tune" / "scenarios.yaml"
METRICS = ("vx_rmse", "vy_rmse", "wz_rmse", "fall", "peak_roll", "peak_pitch", "energy_per_m", "torque_rms",
           "slip_m", "mpc_ms", "time_s", "final_err_m", "missed")
MIN_DISTANCE_M = 1.0  # energy per metre divides by at least this (a stand-still scenario walks ~0 m)
# the metrics that make up "tracking" in the two-objective mode (the other objective is energy_per_m)
ENERGY_METRICS = ("energy_per_m", "torque_rms")


class ScenarioError(ValueError):
    """A scenarios file or a scenario name is wrong; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PushSpec(_Strict):
    count: int = Field(0, ge=0, le=50)
    force_n: tuple[float, float] = (30.0, 60.0)
    duration_s: float = Field(0.2, gt=0.0, le=2.0)

    @field_validator("force_n")
    @classmethod
    def _ordered(cls, v):
        if not 0.0 <= v[0] <= v[1]:
            raise ValueError("force_n: [low, high] with 0 <= low <= high")
        return v


class Scenario(_Strict):
    name: str = ""
    description: str = ""
    kind: Literal["profile", "goto", "corridor"] = "profile"
    profile: str | list[tuple[str, float, tuple[float, float, float]]] | None = None
    command_scale: tuple[float, float] = (1.0, 1.0)
    pushes: PushSpec = PushSpec()
    friction: float | None = Field(None, gt=0.0, le=2.0)
    slip_patches: bool = False
    faults: Literal["none", "mild", "field"] = "none"
    payload_kg: float = Field(0.0, ge=0.0, le=10.0)
    targets: int = Field(3, ge=1, le=20)  # goto
    timeout_s: float = Field(20.0, gt=0.0)  # tracker: per target (goto) or for the route (corridor)
    weights: dict[str, float] = {}

    @property
    def seeded(self) -> bool:
        """Whether the seed changes the run: a command-scale range, pushes, a fault preset, the patches, random
        go-to targets. A scenario without any runs the same under every seed."""
        return (self.command_scale[0] != self.command_scale[1] or self.pushes.count > 0 or self.faults != "none"
                or self.slip_patches or self.kind == "goto")

    @field_validator("weights")
    @classmethod
    def _known_weights(cls, v):
        bad = sorted(set(v) - set(METRICS))
        if bad:
            raise ValueError(f"unknown metric(s) {bad}; metrics: {', '.join(METRICS)}")
        return v


class ScenarioSet(_Strict):
    version: int
    weights: dict[str, float]
    profiles: dict[str, list[tuple[str, float, tuple[float, float, float]]]] = {}
    scenarios: dict[str, Scenario]

    @field_validator("weights")
    @classmethod
    def _all_weights(cls, v):
        return Scenario._known_weights(v)

    def get(self, name: str) -> Scenario:
        if name not in self.scenarios:
            raise ScenarioError(f"scenario {name!r}: not in the scenarios file (known: {', '.join(self.scenarios)})")
        return self.scenarios[name]

    def profile_of(self, sc: Scenario) -> tuple:
        if sc.kind != "profile":
            return ()
        if isinstance(sc.profile, str):
            if sc.profile not in self.profiles:
                raise ScenarioError(f"scenario {sc.name!r}: profile {sc.profile!r} is not defined "
                                    f"(profiles: {', '.join(self.profiles)})")
            return tuple(self.profiles[sc.profile])
        if not sc.profile:
            raise ScenarioError(f"scenario {sc.name!r}: a profile scenario needs `profile`")
        return tuple(sc.profile)

    def weights_of(self, sc: Scenario) -> dict[str, float]:
        return {**self.weights, **sc.weights}


def load_scenarios(path: str | Path | None = None) -> ScenarioSet:
    """The scenario set of ``path`` (default: the shipped one); a clear error naming the file otherwise."""
    path = Path(path) if path else SCENARIOS_FILE
    data = read_yaml(path, "scenarios", ScenarioError)
    try:
        for name, sc in (data.get("scenarios") or {}).items():
            if isinstance(sc, dict):
                sc.setdefault("name", name)
        out = ScenarioSet.model_validate(data)
    except ValidationError as exc:
        lines = [f"{path}: invalid scenarios file"]
        lines += [f"  {'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()]
        raise ScenarioError("\n".join(lines)) from None
    for sc in out.scenarios.values():
        out.profile_of(sc)  # undefined profiles fail at load, not mid-study
    return out


@lru_cache(maxsize=4)
def shipped_scenarios() -> ScenarioSet:
    return load_scenarios()


# ---- the recorded run ----------------------------------------------------------------------------
@dataclass
class Trajectory:
    """One scenario run, tick by tick (ground truth). ``scored`` masks the ticks the RMSE counts."""

    dt: float
    t: np.ndarray  # (N,)
    cmd: np.ndarray  # (N, 3) commanded vx, vy (body), wz
    vel: np.ndarray  # (N, 3) measured vx, vy (body), wz
    scored: np.ndarray  # (N,) bool
    rpy: np.ndarray  # (N, 3)
    base_xy: np.ndarray  # (N, 2)
    tau: np.ndarray  # (N, 12) joint torques
    qd: np.ndarray  # (N, 12) joint velocities
    foot_xy: np.ndarray  # (N, 4, 2) foot positions
    foot_contact: np.ndarray  # (N, 4) bool
    fell: bool = False
    mpc_ms: list[float] = field(default_factory=list)
    tracker: dict[str, float] = field(default_factory=dict)  # time_s, final_err_m, missed (tracker scenarios)

    @classmethod
    def empty(cls, n: int, dt: float) -> "Trajectory":
        z = np.zeros
        return cls(dt, z(n), z((n, 3)), z((n, 3)), z(n, bool), z((n, 3)), z((n, 2)), z((n, 12)), z((n, 12)),
                   z((n, 4, 2)), z((n, 4), bool))

    def cut(self, n: int) -> "Trajectory":
        """The first ``n`` ticks (a run stopped at a fall)."""
        keep = {k: getattr(self, k)[:n] for k in ("t", "cmd", "vel", "scored", "rpy", "base_xy", "tau", "qd",
                                                 "foot_xy", "foot_contact")}
        return Trajectory(self.dt, fell=self.fell, mpc_ms=self.mpc_ms, tracker=self.tracker, **keep)


def score_metrics(tr: Trajectory) -> dict[str, float]:
    """The metrics of one run (see the scenarios file's header for their definitions)."""
    m: dict[str, float] = {}
    err = (tr.vel - tr.cmd)[tr.scored]
    rmse = np.sqrt(np.mean(err ** 2, axis=0)) if len(err) else np.zeros(3)
    m["vx_rmse"], m["vy_rmse"], m["wz_rmse"] = (float(v) for v in rmse)
    m["fall"] = float(tr.fell)
    m["peak_roll"] = float(np.max(np.abs(tr.rpy[:, 0]))) if len(tr.t) else 0.0
    m["peak_pitch"] = float(np.max(np.abs(tr.rpy[:, 1]))) if len(tr.t) else 0.0
    energy = float(np.sum(np.abs(tr.tau * tr.qd)) * tr.dt)
    distance = float(np.sum(np.linalg.norm(np.diff(tr.base_xy, axis=0), axis=1))) if len(tr.t) > 1 else 0.0
    m["energy_j"] = energy
    m["distance_m"] = distance
    m["energy_per_m"] = energy / max(distance, MIN_DISTANCE_M)
    m["torque_rms"] = float(np.sqrt(np.mean(tr.tau ** 2))) if len(tr.t) else 0.0
    # a foot that is in contact on two consecutive ticks and moved in between slid that far
    both = tr.foot_contact[1:] & tr.foot_contact[:-1]
    step = np.linalg.norm(np.diff(tr.foot_xy, axis=0), axis=2)
    m["slip_m"] = float(np.sum(step[both]))
    m["mpc_ms"] = float(np.median(tr.mpc_ms)) if tr.mpc_ms else 0.0
    m["time_s"] = float(tr.tracker.get("time_s", 0.0))
    m["final_err_m"] = float(tr.tracker.get("final_err_m", 0.0))
    m["missed"] = float(tr.tracker.get("missed", 0.0))
    return m


def weighted_score(metrics: dict[str, float], weights: dict[str, float], skip: tuple[str, ...] = ()) -> float:
    return float(sum(w * metrics[k] for k, w in weights.items() if k not in skip))


# ---- simulation ----------------------------------------------------------------------------------
def scenario_rng(name: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(name.encode())])


class _Recorder:
    """Fills a :class:`Trajectory` from the simulator after every tick."""

    def __init__(self, sim: SimGo2, n: int):
        m = sim.model
        self.sim = sim
        self.tr = Trajectory.empty(n, sim.dt)
        self.feet = np.array([m.geom(leg).id for leg in go2.UNITREE_LEGS])
        self.touch = [(m.sensor_adr[m.sensor(f"{leg}_touch").id]) for leg in go2.UNITREE_LEGS]
        self.qv = np.array([m.jnt_dofadr[m.joint(j).id] for j in go2.JOINT_NAMES])
        self.act = np.array([m.actuator(a).id for a in go2.MOTOR_NAMES])
        self.n = 0

    def record(self, cmd, scored: bool) -> bool:
        """Record the state the last step produced; True if the robot is down (fall thresholds of the bench)."""
        d, tr, k = self.sim.data, self.tr, self.n
        gt = self.sim.ground_truth()
        tr.t[k] = gt.time
        tr.cmd[k] = cmd
        tr.vel[k] = (gt.lin_vel_body[0], gt.lin_vel_body[1], gt.ang_vel_body[2])
        tr.scored[k] = scored
        tr.rpy[k] = gt.rpy
        tr.base_xy[k] = gt.pos[:2]
        tr.tau[k] = d.actuator_force[self.act]
        tr.qd[k] = d.qvel[self.qv]
        tr.foot_xy[k] = d.geom_xpos[self.feet, :2]
        tr.foot_contact[k] = d.sensordata[self.touch] > CONTACT_THRESHOLD
        self.n += 1
        return bool(gt.pos[2] < FALL_HEIGHT or abs(gt.rpy[0]) > FALL_ANGLE or abs(gt.rpy[1]) > FALL_ANGLE)

    def done(self, fell: bool, mpc_ms: list[float], tracker: dict | None = None) -> Trajectory:
        self.tr.fell = fell
        self.tr.mpc_ms = list(mpc_ms)
        self.tr.tracker = dict(tracker or {})
        return self.tr.cut(self.n)


@dataclass
class PushEvent:
    start_tick: int
    ticks: int
    force_world: np.ndarray


def draw_pushes(spec: PushSpec, rng: np.random.Generator, first_s: float, last_s: float, dt: float) -> list[PushEvent]:
    """``spec.count`` pushes at random times in [first_s, last_s], one per equal slot, random direction."""
    out = []
    if spec.count == 0:
        return out
    slots = np.linspace(first_s, last_s - spec.duration_s, spec.count + 1)
    for j in range(spec.count):
        t = rng.uniform(slots[j], slots[j + 1])
        f = rng.uniform(*spec.force_n)
        a = rng.uniform(-math.pi, math.pi)
        out.append(PushEvent(int(round(t / dt)), int(round(spec.duration_s / dt)),
                             np.array([f * math.cos(a), f * math.sin(a), 0.0])))
    return out


def _scenario_config(cfg: RunConfig, sc: Scenario, seed: int) -> RunConfig:
    cfg = cfg.with_overrides({"seed": int(seed), "faults.preset": sc.faults, "robot.start": "standing",
                              "navigation.depth_odometry": False})
    return cfg


def _push_force(pushes: list[PushEvent], k: int) -> np.ndarray:
    for p in pushes:
        if p.start_tick <= k < p.start_tick + p.ticks:
            return p.force_world
    return np.zeros(3)


def run_profile(cfg: RunConfig, sc: Scenario, profile: tuple, seed: int) -> Trajectory:
    from talk2escape.control.locomotion import LocomotionController

    rng = scenario_rng(sc.name, seed)
    scale = float(rng.uniform(*sc.command_scale))
    cfg = _scenario_config(cfg, sc, seed)
    sim = make_sim(cfg, sc.friction, slip_patches=sc.slip_patches)
    add_trunk_payload(sim, sc.payload_kg)
    ctrl = LocomotionController(cfg.locomotion, dt=sim.dt)
    bounds = np.cumsum([0.0] + [d for _, d, _ in profile])
    n = int(round(bounds[-1] / sim.dt))
    pushes = draw_pushes(sc.pushes, rng, min(1.0, 0.3 * bounds[-1]), bounds[-1], sim.dt)
    rec = _Recorder(sim, n)
    seg, fell = -1, False
    for k in range(n):
        t = k * sim.dt
        while seg + 1 < len(profile) and t >= bounds[seg + 1] - 1e-9:
            seg += 1
            cmd = scale * np.asarray(profile[seg][2], float)
            ctrl.set_command(*cmd)
        if pushes:
            sim.apply_perturbation(_push_force(pushes, k))
        sim.write_command(ctrl.update(sim.read_state()))
        sim.step()
        if rec.record(cmd, t + sim.dt - bounds[seg] > SETTLE_S):
            fell = True
            break  # a fall ends the run: the penalty says the rest
    sim.close()
    return rec.done(fell, ctrl.mpc_cpu_ms)


def run_tracker(cfg: RunConfig, sc: Scenario, seed: int) -> Trajectory:
    """A go-to chain (open room) or the corridor route through a doorway, through the robot stack."""
    from talk2escape.navigation.stack import RobotStack

    rng = scenario_rng(sc.name, seed)
    cfg = _scenario_config(cfg, sc, seed)
    if sc.kind == "goto":
        from talk2escape.sim.worlds.base import OpenRoom, random_targets

        world = OpenRoom()
        legs = [[p] for p in random_targets(sc.targets, int(rng.integers(1 << 30)), min_d=1.0, max_d=2.5)]
        budget = sc.timeout_s * sc.targets
    else:
        from talk2escape.sim.worlds.corridor import CorridorWorld

        world = CorridorWorld()
        legs = [[np.array(p, float) for p in world.route]]
        budget = sc.timeout_s
    sim = SimGo2(cfg, world=world)
    add_trunk_payload(sim, sc.payload_kg)
    stack = RobotStack(sim, cfg)
    pushes = draw_pushes(sc.pushes, rng, 1.0, budget, sim.dt)
    rec = _Recorder(sim, int(round((budget + 1.0) / sim.dt)) + len(legs))
    fell, missed, errs, k = False, 0, [], 0
    # the odometry frame starts at the spawn (identity), so world targets are odometry targets
    for i, leg in enumerate(legs):
        if fell:
            missed += len(legs) - i
            break
        if len(leg) > 1:
            stack.follow(np.array([stack.pose2d[:2]] + leg))
        else:
            stack.go_to(*leg[0])
        t_leg = sim.time
        while not stack.arrived and sim.time - t_leg < (sc.timeout_s if sc.kind == "goto" else budget) \
                and rec.n < len(rec.tr.t):
            if pushes:
                sim.apply_perturbation(_push_force(pushes, k))
            stack.tick()
            k += 1
            if rec.record(stack.loco.command.copy(), True):
                fell = True
                break
        err = float(np.linalg.norm(sim.ground_truth().pos[:2] - leg[-1]))
        errs.append(err)
        missed += (not stack.arrived) or fell
    stack.hold()
    tracker = {"time_s": sim.time, "final_err_m": float(np.mean(errs)) if errs else 0.0, "missed": missed}
    sim.close()
    return rec.done(fell, stack.loco.mpc_cpu_ms, tracker)


def run_scenario(cfg: RunConfig, name: str, seed: int, scenarios: ScenarioSet | None = None) -> dict[str, Any]:
    """Simulate scenario ``name`` under ``seed``: ``{"scenario", "seed", "metrics", "score", "trajectory"}``."""
    scenarios = scenarios or shipped_scenarios()
    sc = scenarios.get(name)
    tr = run_profile(cfg, sc, scenarios.profile_of(sc), seed) if sc.kind == "profile" else run_tracker(cfg, sc, seed)
    metrics = score_metrics(tr)
    weights = scenarios.weights_of(sc)
    return {"scenario": name, "seed": int(seed), "metrics": {k: round(v, 5) for k, v in metrics.items()},
            "score": round(weighted_score(metrics, weights), 5),
            "tracking_score": round(weighted_score(metrics, weights, skip=ENERGY_METRICS), 5),
            "trajectory": tr}


def describe(scenarios: ScenarioSet) -> list[dict[str, Any]]:
    """One row per scenario for ``t2e tune scenarios``."""
    rows = []
    for name, sc in scenarios.scenarios.items():
        prof = scenarios.profile_of(sc)
        seconds = sum(d for _, d, _ in prof) if prof else None
        rows.append({"name": name, "kind": sc.kind, "seconds": seconds, "description": sc.description,
                     "weights_override": sc.weights or None})
    return rows

