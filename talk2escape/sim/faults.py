"""Seeded fault injection: make the simulator as unkind as the field.

Each fault is switchable through :class:`~talk2escape.config.FaultConfig`; a preset fills the
fields left null. The injector corrupts what the robot *reports* (IMU, encoders, camera) and
perturbs the physics (slippery floor, slips, pushes); ground truth stays clean for the metrics.

Preset numbers and where they come from
---------------------------------------
* Gyro yaw bias. A BMI088-class MEMS gyro (the class of IMU on Unitree's boards) specifies a
  zero-rate offset of up to +-1 deg/s before calibration and ~0.015 deg/s/K thermal drift; after a
  stand-still calibration a residual of ~0.1-0.3 deg/s is typical on a warming robot. The onboard
  attitude filter has no absolute yaw reference, so the bias integrates into yaw.
  field: 0.25 deg/s initial + 0.02 deg/s/sqrt(s) walk; mild: 0.05 deg/s + 0.005.
* Leg-odometry scale error. Proprioceptive legged odometry drifts by a few percent of distance
  (Bloesch et al., RSS 2013 and later Go1/Go2 reports: 2-10 %), from leg-length calibration,
  foot rolling and compliance. Modelled as a scale error on the joint-velocity readings.
  field: 5 %; mild: 2 %.
* Slippery floor. Polished tile or a wet floor has a rubber friction coefficient of ~0.2-0.3
  (vs ~0.8 on dry tile). field: 3 patches of 1.2 m at mu 0.25; mild: 1 patch at mu 0.35.
* Slip events: brief one-foot friction drops (dust, a cable, a rug edge). field: 0.1 /s of
  0.15 s at mu 0.1; mild: none.
* Pushes. Bumps from people and furniture; field: 20 N for 0.2 s every ~10 s on average.
* Depth noise. Intel's D435 datasheet: RMS error < 2 % at 2 m; stereo error grows with z^2
  (sigma = z^2 * subpixel / (f * baseline)); field sigma = 0.005 z^2 (2 cm at 2 m),
  mild 0.002 z^2. Holes (no return on dark, shiny or thin surfaces): field 3 %, mild 1 %.
* Dropped frames: USB hiccups on an onboard computer, field 2 %, mild 0.5 %.
* Camera latency: D435 frame-to-host latency is ~30-60 ms; field 0.05 s, mild 0.03 s.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import mujoco
import numpy as np
from numba import njit

from talk2escape.config import FaultConfig

PRESETS: dict[str, dict[str, float]] = {
    "none": dict(gyro_bias_init_dps=0.0, gyro_bias_walk_dps_rt_s=0.0, leg_odom_scale_error=0.0, slip_patches=0,
                 slip_patch_friction=0.25, slip_patch_size_m=1.2, slip_event_rate_hz=0.0, slip_event_friction=0.1,
                 slip_event_duration_s=0.15, push_interval_s=0.0, push_force_n=0.0, push_duration_s=0.2,
                 depth_noise_coeff=0.0, depth_hole_fraction=0.0, dropped_frame_prob=0.0, camera_latency_s=0.0),
    "mild": dict(gyro_bias_init_dps=0.05, gyro_bias_walk_dps_rt_s=0.005, leg_odom_scale_error=0.02, slip_patches=1,
                 slip_patch_friction=0.35, slip_patch_size_m=1.2, slip_event_rate_hz=0.0, slip_event_friction=0.1,
                 slip_event_duration_s=0.15, push_interval_s=0.0, push_force_n=0.0, push_duration_s=0.2,
                 depth_noise_coeff=0.002, depth_hole_fraction=0.01, dropped_frame_prob=0.005, camera_latency_s=0.03),
    "field": dict(gyro_bias_init_dps=0.25, gyro_bias_walk_dps_rt_s=0.02, leg_odom_scale_error=0.05, slip_patches=3,
                  slip_patch_friction=0.25, slip_patch_size_m=1.2, slip_event_rate_hz=0.1, slip_event_friction=0.1,
                  slip_event_duration_s=0.15, push_interval_s=10.0, push_force_n=20.0, push_duration_s=0.2,
                  depth_noise_coeff=0.005, depth_hole_fraction=0.03, dropped_frame_prob=0.02, camera_latency_s=0.05),
}


@dataclass(frozen=True)
class FaultParams:
    preset: str
    seed: int
    gyro_bias_init_dps: float
    gyro_bias_walk_dps_rt_s: float
    leg_odom_scale_error: float
    slip_patches: int
    slip_patch_friction: float
    slip_patch_size_m: float
    slip_event_rate_hz: float
    slip_event_friction: float
    slip_event_duration_s: float
    push_interval_s: float
    push_force_n: float
    push_duration_s: float
    depth_noise_coeff: float
    depth_hole_fraction: float
    dropped_frame_prob: float
    camera_latency_s: float

    @property
    def any(self) -> bool:
        return any(v for k, v in asdict(self).items() if k not in ("preset", "seed", "slip_patch_friction",
                                                                    "slip_patch_size_m", "slip_event_friction",
                                                                    "slip_event_duration_s", "push_duration_s"))


def resolve_faults(cfg: FaultConfig, run_seed: int = 0) -> FaultParams:
    """Preset values for every field left null; explicit fields win."""
    values = dict(PRESETS[cfg.preset])
    for key in values:
        v = getattr(cfg, key)
        if v is not None:
            values[key] = v
    values["slip_patches"] = int(values["slip_patches"])
    return FaultParams(preset=cfg.preset, seed=run_seed if cfg.seed is None else cfg.seed, **values)


# ---- world-level faults (added when the scene is composed) --------------------------------------
def slip_patch_centres(params: FaultParams, around: tuple[float, float] = (0.0, 0.0),
                       radius: float = 3.0) -> list[tuple[float, float]]:
    """Where the slippery patches lie (seeded), within ``radius`` of ``around``."""
    rng = np.random.default_rng([params.seed, 101])
    centres = []
    for _ in range(params.slip_patches):
        r = radius * math.sqrt(rng.uniform(0.05, 1.0))
        a = rng.uniform(-math.pi, math.pi)
        centres.append((around[0] + r * math.cos(a), around[1] + r * math.sin(a)))
    return centres


def add_slip_patches(spec: mujoco.MjSpec, params: FaultParams, centres: list[tuple[float, float]] | None = None,
                     around: tuple[float, float] = (0.0, 0.0), radius: float = 3.0) -> list[tuple[float, float]]:
    """Mark the slippery patches on the floor (a thin film that looks like floor, as a wet tile does).

    The film has no collision of its own: a soft rubber foot sinks a couple of centimetres into a
    thin box and would touch the floor underneath too, getting its grip back. Instead the injector
    gives a foot the patch's friction while the foot is over a patch (the foot's geom priority makes
    its friction the one MuJoCo uses).
    """
    if params.slip_patches <= 0:
        return []
    centres = list(centres) if centres is not None else slip_patch_centres(params, around, radius)
    h = params.slip_patch_size_m / 2
    for i, (x, y) in enumerate(centres):
        spec.worldbody.add_geom(
            name=f"floor/slip_patch/{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[x, y, 0.0005],
            size=[h, h, 0.0005], rgba=[0.52, 0.49, 0.45, 1.0], contype=0, conaffinity=0,
            friction=[params.slip_patch_friction, 0.005, 0.0001])
    return centres


# ---- runtime faults -----------------------------------------------------------------------------
@njit(cache=True)
def _set_foot_friction(geom_xpos, foot_geoms, own_mu, patches, patch_mu, slip_foot, slip_mu, geom_friction):
    """Each foot's sliding friction: its own, the patch's while over a patch (x, y, half size), the
    slip event's on ``slip_foot`` (-1: none). Every physics step, so compiled."""
    for i in range(foot_geoms.shape[0]):
        g = foot_geoms[i]
        mu = own_mu[i]
        x, y = geom_xpos[g, 0], geom_xpos[g, 1]
        for k in range(patches.shape[0]):
            if abs(patches[k, 0] - x) <= patches[k, 2] and abs(patches[k, 1] - y) <= patches[k, 2]:
                mu = min(mu, patch_mu)
                break
        if i == slip_foot:
            mu = min(mu, slip_mu)
        geom_friction[g, 0] = mu


@dataclass
class FaultStats:
    slip_events: int = 0
    pushes: int = 0
    dropped_frames: int = 0
    frames: int = 0


class FaultInjector:
    """Per-step physics perturbations and per-reading sensor corruption, all from one seeded RNG."""

    def __init__(self, params: FaultParams, model: mujoco.MjModel, foot_geoms: list[int], base_body: int):
        self.p = params
        self.rng = np.random.default_rng([params.seed, 7])
        self._frame_rng = np.random.default_rng([params.seed, 11])
        self.dt = model.opt.timestep
        self.stats = FaultStats()
        self.yaw_bias = math.radians(params.gyro_bias_init_dps) * self.rng.standard_normal()
        self.yaw_error = 0.0  # integral of the bias: how far the reported yaw has drifted
        self._foot_geoms = np.asarray(foot_geoms, int)
        self._foot_friction = model.geom_friction[foot_geoms, 0].copy()
        self._base = base_body
        self._patches = np.array([[model.geom_pos[g][0], model.geom_pos[g][1], model.geom_size[g][0]]
                                  for g in range(model.ngeom) if model.geom(g).name.startswith("floor/slip_patch/")],
                                 float).reshape(-1, 3)
        self._slip_until = -1.0
        self._slip_foot = -1
        self._push_until = -1.0
        self._push_force = np.zeros(3)
        self._next_push = self._draw_push_gap()

    def _draw_push_gap(self) -> float:
        if self.p.push_interval_s <= 0 or self.p.push_force_n <= 0:
            return math.inf
        return float(self.rng.exponential(self.p.push_interval_s))

    # called before every physics step
    def pre_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        t = float(data.time)
        walk = math.radians(self.p.gyro_bias_walk_dps_rt_s)
        if walk:
            self.yaw_bias += walk * math.sqrt(self.dt) * self.rng.standard_normal()
        self.yaw_error += self.yaw_bias * self.dt
        # one-foot slip events
        if self._slip_foot >= 0 and t >= self._slip_until:
            self._slip_foot = -1
        if self._slip_foot < 0 and self.p.slip_event_rate_hz > 0 and self.rng.random() < self.p.slip_event_rate_hz * self.dt:
            self._slip_foot = int(self.rng.integers(len(self._foot_geoms)))
            self._slip_until = t + self.p.slip_event_duration_s
            self.stats.slip_events += 1
        # each foot's friction: its own, the patch's while over a patch, the slip's during an event
        _set_foot_friction(data.geom_xpos, self._foot_geoms, self._foot_friction, self._patches,
                           self.p.slip_patch_friction, self._slip_foot, self.p.slip_event_friction,
                           model.geom_friction)
        # lateral pushes (perpendicular to the body heading, random side)
        if t >= self._next_push:
            R = data.xmat[self._base].reshape(3, 3)
            side = R[:, 1] * (1.0 if self.rng.random() < 0.5 else -1.0)
            side[2] = 0.0
            self._push_force = self.p.push_force_n * side / (np.linalg.norm(side) + 1e-9)
            self._push_until = t + self.p.push_duration_s
            self._next_push = t + self._draw_push_gap()
            self.stats.pushes += 1
        if t < self._push_until:
            data.xfrc_applied[self._base, :3] = self._push_force
        elif self._push_until > 0:
            data.xfrc_applied[self._base, :3] = 0.0
            self._push_until = -1.0

    # sensor corruption ----------------------------------------------------------------------
    def corrupt_imu(self, quat: np.ndarray, gyro: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The IMU's attitude filter integrates the yaw bias: yaw drifts, the gyro reads biased."""
        if not self.yaw_error and not self.yaw_bias:
            return quat, gyro
        h = 0.5 * self.yaw_error
        ch, sh = math.cos(h), math.sin(h)
        w, x, y, z = quat.tolist()
        # (cos h, 0, 0, sin h) * quat, written out (500 Hz)
        out = np.array([ch * w - sh * z, ch * x - sh * y, ch * y + sh * x, ch * z + sh * w])
        # bias about the world vertical, expressed in the IMU frame: bias R^T (0, 0, 1), R's third row
        b = self.yaw_bias
        g0, g1, g2 = gyro.tolist()
        g = np.array([g0 + b * 2.0 * (x * z - w * y), g1 + b * 2.0 * (y * z + w * x),
                      g2 + b * (1.0 - 2.0 * (x * x + y * y))])
        return out, g

    def corrupt_joint_velocity(self, dq: np.ndarray) -> np.ndarray:
        return dq * (1.0 + self.p.leg_odom_scale_error) if self.p.leg_odom_scale_error else dq

    def drop_frame(self) -> bool:
        self.stats.frames += 1
        if self.p.dropped_frame_prob and self._frame_rng.random() < self.p.dropped_frame_prob:
            self.stats.dropped_frames += 1
            return True
        return False

    def corrupt_depth(self, depth: np.ndarray) -> np.ndarray:
        return corrupt_depth(depth, self.p.depth_noise_coeff, self.p.depth_hole_fraction, self._frame_rng)


def corrupt_depth(depth: np.ndarray, noise_coeff: float, hole_fraction: float, rng: np.random.Generator) -> np.ndarray:
    """Range-dependent Gaussian noise (sigma = c z^2) and blob-shaped holes (reads 0)."""
    out = depth.astype(np.float32, copy=True)
    valid = out > 0
    if noise_coeff > 0:
        z = out[valid]
        # float32 draws: half the cost of float64 ones for a whole frame (every forward frame, 5-10 Hz)
        out[valid] = z + np.float32(noise_coeff) * z * z * rng.standard_normal(z.shape, dtype=np.float32)
    if hole_fraction > 0:
        h, w = out.shape
        target = hole_fraction * h * w
        lost = 0
        mask = np.zeros((h, w), bool)
        while lost < target:
            rh, rw = rng.integers(2, max(3, h // 12)), rng.integers(2, max(3, w // 12))
            r0, c0 = rng.integers(0, h - rh), rng.integers(0, w - rw)
            mask[r0:r0 + rh, c0:c0 + rw] = True
            lost = int(mask.sum())
        out[mask] = 0.0
    return out
