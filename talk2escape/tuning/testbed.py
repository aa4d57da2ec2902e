"""``t2e bench locomotion``: the convex-MPC trot controller on a fixed command profile.

Profile: stand 2 s; vx 0.5 m/s for 5 s; wz 1.0 rad/s for 3 s; vy 0.3 m/s for 3 s;
vx -0.3 m/s for 3 s; stop 2 s. Everything goes through the robot interface (read_state /
write_command / step); the controller sees only LowState. MuJoCo ground truth is used for the metrics
(and, with ``--estimator ground_truth``, fed to the debugging estimator).

Metrics: ``real_time_factor`` (simulated s per wall s, this process, no rendering; controller,
simulator and metric bookkeeping all included), ``mpc_ms_p50/p99`` (build + solve per MPC cycle),
``vx/vy/wz_rmse`` (ground-truth base velocity in the body frame against the command, every segment
after 0.5 s of settling), ``falls`` (base below 0.15 m or |roll| or |pitch| above 0.8 rad),
``max_abs_roll/pitch``.

``--push``: 30 N lateral (body y, alternating sign) for 0.2 s every 3 s, through
``SimGo2.apply_perturbation``, listed in ``pushes``.
``--friction MU``: floor friction MU. The Go2's foot geoms have ``priority=1``, and for a contact
between geoms of different priority MuJoCo takes the friction of the higher-priority geom (not the
max of the two), so the floor value alone would be ignored: the benchmark sets the foot friction
(``robot.foot_friction``) to MU as well and reports the friction MuJoCo actually used in the
foot-floor contacts (``friction.contact_measured``).
``--slip-patches``: the ``field`` fault preset's slippery patches (1.2 m squares at mu 0.25, feet only,
through the same :class:`~talk2escape.sim.faults.FaultInjector` that runs in episodes) laid on the
profile's path: one on the forward stretch, one under the in-place turn, one on the lateral/backward
stretch (``SLIP_PATCH_CENTRES``); the rest of the floor keeps its friction. ``slip`` reports what the
controller's slip detector saw (ticks and onsets, share of time with a foot over a patch, lowest MPC mu).
``--payload KG``: a mass added to the simulated trunk (at its centre of mass, box inertia 0.3 x 0.2 x
0.1 m); the controller is not told (its model keeps ``locomotion.payload_mass``) unless the run
configuration says so: the disturbance observer has to take up the weight.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from talk2escape.config import RunConfig
from talk2escape.control.locomotion import LocomotionController
from talk2escape.robot import go2
from talk2escape.config import FaultConfig
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.faults import FaultInjector, FaultParams, add_slip_patches, resolve_faults
from talk2escape.sim.worlds import EmptyWorld

PROFILE: tuple[tuple[str, float, tuple[float, float, float]], ...] = (
    ("stand", 2.0, (0.0, 0.0, 0.0)),
    ("forward", 5.0, (0.5, 0.0, 0.0)),
    ("turn", 3.0, (0.0, 0.0, 1.0)),
    ("lateral", 3.0, (0.0, 0.3, 0.0)),
    ("backward", 3.0, (-0.3, 0.0, 0.0)),
    ("stop", 2.0, (0.0, 0.0, 0.0)),
)
SETTLE_S = 0.5
FALL_HEIGHT = 0.15
FALL_ANGLE = 0.8
PUSH_FORCE = 30.0
PUSH_DURATION = 0.2
PUSH_PERIOD = 3.0
# the profile's path on a grippy floor ends the forward stretch near (2.45, 0), turns there to yaw
# ~3 rad, then goes sideways to ~(2.35, -0.9) and backwards to ~(3.2, -0.8)
SLIP_PATCH_CENTRES = ((1.0, 0.0), (2.45, 0.0), (2.9, -0.95))


@dataclass
class Push:
    start: float
    force_world: np.ndarray

    def as_dict(self) -> dict:
        return {"t": round(self.start, 3), "duration_s": PUSH_DURATION,
                "force_world_N": [round(float(f), 2) for f in self.force_world]}


@dataclass
class SlipPatchWorld(EmptyWorld):
    """The empty floor with the field preset's slippery patches at fixed places."""

    name: str = "empty_slip_patches"
    centres: tuple[tuple[float, float], ...] = SLIP_PATCH_CENTRES
    patch_params: FaultParams | None = None

    def add_to(self, spec: mujoco.MjSpec) -> None:
        super().add_to(spec)
        add_slip_patches(spec, self.patch_params, centres=list(self.centres))


def slip_patch_params(n: int = len(SLIP_PATCH_CENTRES)) -> FaultParams:
    """The field preset's patch friction and size, and nothing else of the preset."""
    field = resolve_faults(FaultConfig(preset="field"))
    return resolve_faults(FaultConfig(preset="none", slip_patches=n, slip_patch_friction=field.slip_patch_friction,
                                      slip_patch_size_m=field.slip_patch_size_m))


def add_trunk_payload(sim: SimGo2, mass: float, box=(0.3, 0.2, 0.1)) -> None:
    """``mass`` kg more on the simulated trunk, at its centre of mass (box inertia)."""
    if mass <= 0.0:
        return
    m = sim.model
    b = m.body("base").id
    a, w, h = box
    m.body_mass[b] += mass
    m.body_inertia[b] += mass / 12.0 * np.array([w * w + h * h, a * a + h * h, a * a + w * w])
    # (mj_setConst would redo every derived constant from qpos0 and breaks the standing keyframe here;
    # only the subtree masses depend on body_mass)
    while True:
        m.body_subtreemass[b] += mass
        if b == 0:
            break
        b = int(m.body_parentid[b])
    mujoco.mj_forward(m, sim.data)


def make_sim(cfg: RunConfig, friction: float | None = None, slip_patches: bool = False,
             patch_centres=SLIP_PATCH_CENTRES) -> SimGo2:
    """A SimGo2 standing on an empty floor; ``friction`` sets both floor and foot friction (see module doc);
    ``slip_patches`` lays the field preset's patches at ``patch_centres``."""
    if friction is not None:
        cfg = cfg.model_copy(deep=True)
        cfg.robot.foot_friction = float(friction)
    floor = float(friction) if friction is not None else 0.8
    if slip_patches:
        params = slip_patch_params(len(patch_centres))
        world = SlipPatchWorld(floor_friction=floor, centres=tuple(patch_centres), patch_params=params)
    else:
        world = EmptyWorld(floor_friction=floor)
    cfg = cfg.model_copy(deep=True)
    cfg.robot.start = "standing"
    sim = SimGo2(cfg, world=world)
    if slip_patches:
        # patches only: the run configuration's own faults are not stacked on top
        sim.faults = FaultInjector(params, sim.model, [sim.model.geom(leg).id for leg in go2.UNITREE_LEGS],
                                   sim.model.body("base").id)
    return sim


def feet_over_patches(sim: SimGo2) -> np.ndarray:
    """(4,) bool: which feet are over a slippery patch now (ground truth, metrics only)."""
    m, d = sim.model, sim.data
    patches = [g for g in range(m.ngeom) if m.geom(g).name.startswith("floor/slip_patch/")]
    out = np.zeros(4, bool)
    for i, leg in enumerate(go2.UNITREE_LEGS):
        x, y = d.geom_xpos[m.geom(leg).id][:2]
        for g in patches:
            px, py, h = m.geom_pos[g][0], m.geom_pos[g][1], m.geom_size[g][0]
            if abs(px - x) <= h and abs(py - y) <= h:
                out[i] = True
    return out


def _foot_floor_friction(sim: SimGo2, feet: set[int]) -> list[float]:
    d = sim.data
    return [float(d.contact[i].friction[0]) for i in range(d.ncon)
            if d.contact[i].geom1 in feet or d.contact[i].geom2 in feet]


def mujoco_alone_rtf(cfg: RunConfig, seconds: float = 2.0) -> float:
    """Real-time factor of the simulator alone (PD stand, no controller) in this process right now: a
    yardstick for how loaded the machine is while the benchmark runs."""
    from talk2escape.robot.interface import LowCmd

    sim = make_sim(cfg)
    sim.write_command(LowCmd.hold(go2.STAND_Q, kp=40.0, kd=1.0))
    n = int(round(seconds / sim.dt))
    t0 = time.perf_counter()
    for _ in range(n):
        sim.read_state()
        sim.step()
    return n * sim.dt / (time.perf_counter() - t0)


def run_locomotion_bench(cfg: RunConfig, push: bool = False, friction: float | None = None,
                         estimator: str | None = None, profile=PROFILE, slip_patches: bool = False,
                         payload: float = 0.0) -> dict:
    cfg = cfg.model_copy(deep=True)
    if estimator is not None:
        cfg.locomotion.estimator = estimator
    sim = make_sim(cfg, friction, slip_patches=slip_patches)
    add_trunk_payload(sim, payload)
    ctrl = LocomotionController(cfg.locomotion, dt=sim.dt)
    feet = {sim.model.geom(leg).id for leg in go2.UNITREE_LEGS}
    use_truth = cfg.locomotion.estimator == "ground_truth"

    yardstick_before = mujoco_alone_rtf(cfg)
    seg_bounds = np.cumsum([0.0] + [d for _, d, _ in profile])
    total = float(seg_bounds[-1])
    n_ticks = int(round(total / sim.dt))
    errs = {name: [] for name, _, _ in profile}
    est_err = []
    max_roll = max_pitch = 0.0
    falls, fallen = 0, False
    pushes: list[Push] = []
    contact_mu: list[float] = []
    push_sign = 1.0
    push_every, push_len, push_tick = int(round(PUSH_PERIOD / sim.dt)), int(round(PUSH_DURATION / sim.dt)), -1
    seg = -1
    gt = sim.ground_truth()
    slip_ticks = over_ticks = slip_over_ticks = 0
    min_mu = float(cfg.locomotion.mu)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n_ticks):
        t = k * sim.dt
        while seg + 1 < len(profile) and t >= seg_bounds[seg + 1] - 1e-9:
            seg += 1
            ctrl.set_command(*profile[seg][2])
        name, _, cmd = profile[seg]
        if push:
            if k > 0 and k % push_every == 0:
                yaw = sim.ground_truth().yaw
                f = PUSH_FORCE * push_sign * np.array([-math.sin(yaw), math.cos(yaw), 0.0])
                pushes.append(Push(t, f))
                push_tick = k
                push_sign = -push_sign
            active = bool(pushes) and k - push_tick < push_len
            sim.apply_perturbation(pushes[-1].force_world if active else np.zeros(3))
        if use_truth:
            ctrl.estimator.feed(gt)
        state = sim.read_state()
        sim.write_command(ctrl.update(state))
        sim.step()
        # metrics on the state the step produced
        gt = sim.ground_truth()
        roll, pitch = abs(float(gt.rpy[0])), abs(float(gt.rpy[1]))
        max_roll, max_pitch = max(max_roll, roll), max(max_pitch, pitch)
        down = gt.pos[2] < FALL_HEIGHT or roll > FALL_ANGLE or pitch > FALL_ANGLE
        if down and not fallen:
            falls += 1
        fallen = down
        t_seg = t + sim.dt - seg_bounds[seg]
        if t_seg > SETTLE_S:
            errs[name].append((gt.lin_vel_body[0] - cmd[0], gt.lin_vel_body[1] - cmd[1], gt.ang_vel_body[2] - cmd[2]))
        if k % 10 == 0 and ctrl.estimate is not None:
            est_err.append(ctrl.estimate.vel - gt.lin_vel_world)
        if friction is not None and k % 50 == 0:
            contact_mu += _foot_floor_friction(sim, feet)
        raw_slip = bool(ctrl.slip.feet.any())
        slip_ticks += raw_slip
        min_mu = min(min_mu, float(ctrl.slip.mu_feet.min()))
        if slip_patches:
            over = bool(feet_over_patches(sim).any())
            over_ticks += over
            slip_over_ticks += raw_slip and over
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0

    all_err = np.array([e for v in errs.values() for e in v])
    rmse = np.sqrt(np.mean(all_err ** 2, axis=0))
    per_seg = {}
    for name, _, cmd in profile:
        e = np.array(errs[name])
        r = np.sqrt(np.mean(e ** 2, axis=0)) if len(e) else np.full(3, np.nan)
        per_seg[name] = {"command": list(cmd), "vx_rmse": round(float(r[0]), 4), "vy_rmse": round(float(r[1]), 4),
                         "wz_rmse": round(float(r[2]), 4)}
    mpc = np.array(ctrl.mpc_ms)
    est_err = np.array(est_err)
    gt = sim.ground_truth()
    result = {
        "real_time_factor": round(total / wall, 2),
        "mpc_ms_p50": round(float(np.percentile(mpc, 50)), 3),
        "mpc_ms_p99": round(float(np.percentile(mpc, 99)), 3),
        "vx_rmse": round(float(rmse[0]), 4),
        "vy_rmse": round(float(rmse[1]), 4),
        "wz_rmse": round(float(rmse[2]), 4),
        "falls": falls,
        "max_abs_roll": round(max_roll, 4),
        "max_abs_pitch": round(max_pitch, 4),
        "estimator": cfg.locomotion.estimator,
        "pushes": {"enabled": push, "count": len(pushes), "force_N": PUSH_FORCE if push else 0.0,
                   "duration_s": PUSH_DURATION, "period_s": PUSH_PERIOD,
                   "list": [p.as_dict() for p in pushes],
                   "note": "external force via SimGo2.apply_perturbation (xfrc_applied on the base); "
                           "the only external force in the run"},
        "friction": {"floor": friction if friction is not None else 0.8,
                     "foot": friction if friction is not None else cfg.robot.foot_friction,
                     "contact_measured": ([round(min(contact_mu), 4), round(max(contact_mu), 4)]
                                          if contact_mu else None),
                     "mpc_mu": cfg.locomotion.mu},
        "slip": {"patches": ([list(c) for c in SLIP_PATCH_CENTRES] if slip_patches else None),
                 "patch_friction": slip_patch_params().slip_patch_friction if slip_patches else None,
                 "detector_ticks": slip_ticks, "detector_onsets": ctrl.slip.events,
                 "detector_ticks_over_patch": slip_over_ticks if slip_patches else None,
                 "time_over_patch_s": round(over_ticks * sim.dt, 3) if slip_patches else None,
                 "min_mpc_mu": round(min_mu, 3)},
        "payload_kg": {"added_to_sim": payload, "controller_payload_mass": cfg.locomotion.payload_mass},
        "segments": per_seg,
        "estimator_vel_rmse": [round(float(x), 4) for x in np.sqrt(np.mean(est_err ** 2, axis=0))],
        "sim_time_s": round(total, 3),
        "wall_time_s": round(wall, 3),
        "cpu_time_s": round(cpu, 3),
        "mujoco_alone_real_time_factor": round(0.5 * (yardstick_before + mujoco_alone_rtf(cfg)), 1),
        "real_time_factor_cpu": round(total / cpu, 2),  # simulated s per CPU s of this process (less load noise)
        "mpc_cpu_ms_p50": round(float(np.percentile(ctrl.mpc_cpu_ms, 50)), 3),
        "mpc_cpu_ms_p99": round(float(np.percentile(ctrl.mpc_cpu_ms, 99)), 3),
        "mpc_solves": int(len(mpc)),
        "mpc_rate_hz": round(len(mpc) / total, 1),
        "mpc": {"horizon": cfg.locomotion.mpc_horizon, "dt": cfg.locomotion.mpc_dt,
                "every_ticks": cfg.locomotion.mpc_every_ticks},
        "final_pose": {"x": round(float(gt.pos[0]), 3), "y": round(float(gt.pos[1]), 3),
                       "yaw": round(float(gt.yaw), 3)},
        "final_mode": ctrl.mode,
        "final_gait": ctrl.gait.name,
    }
    return result


def render_walk(cfg: RunConfig, out: str, fps: int = 30, width: int = 640, height: int = 480,
                profile=((("stand", 1.0, (0.0, 0.0, 0.0)), ("forward", 3.0, (0.5, 0.0, 0.0)),
                          ("turn", 2.0, (0.3, 0.0, 0.8)), ("stop", 1.0, (0.0, 0.0, 0.0))))) -> dict:
    """An offscreen video (MP4 or GIF by the file suffix) of the trot, with a camera that tracks the base."""
    import imageio.v2 as imageio

    cfg = cfg.model_copy(deep=True)
    sim = make_sim(cfg)
    ctrl = LocomotionController(cfg.locomotion, dt=sim.dt)
    use_truth = cfg.locomotion.estimator == "ground_truth"
    m = sim.model
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, height)
    renderer = mujoco.Renderer(m, height=height, width=width)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = 1.6, -20.0, 135.0
    every = max(1, int(round(1.0 / (fps * sim.dt))))
    total = sum(d for _, d, _ in profile)
    bounds = np.cumsum([0.0] + [d for _, d, _ in profile])
    kw = {"fps": fps} if str(out).lower().endswith(".mp4") else {"duration": 1.0 / fps, "loop": 0}
    if str(out).lower().endswith(".mp4"):
        kw.update(codec="libx264", quality=7, macro_block_size=8)
    frames = 0
    with imageio.get_writer(out, **kw) as writer:
        seg = -1
        for k in range(int(round(total / sim.dt))):
            t = k * sim.dt
            while seg + 1 < len(profile) and t >= bounds[seg + 1] - 1e-9:
                seg += 1
                ctrl.set_command(*profile[seg][2])
            if use_truth:
                ctrl.estimator.feed(sim.ground_truth())
            sim.write_command(ctrl.update(sim.read_state()))
            sim.step()
            if k % every == 0:
                cam.lookat[:] = sim.data.qpos[0:3]
                cam.lookat[2] = 0.2
                renderer.update_scene(sim.data, camera=cam)
                writer.append_data(renderer.render())
                frames += 1
    renderer.close()
    gt = sim.ground_truth()
    return {"out": str(out), "frames": frames, "fps": fps, "sim_time_s": total,
            "final_pose": [round(float(gt.pos[0]), 3), round(float(gt.pos[1]), 3), round(float(gt.yaw), 3)],
            "final_mode": ctrl.mode}
