"""Depth odometry: kiss-icp on body-frame clouds from the servo camera, fused with leg/IMU odometry.

Pipeline (see docs/odometry.md)
-------------------------------
1. The caller feeds the leg/IMU odometry pose (the locomotion estimator's ``odom <- base``, 4x4) as
   often as it likes with :meth:`DepthOdometry.update_leg`. Perception never talks to the
   estimator or the simulator itself: it only sees poses and camera frames.
2. At ``rate_hz`` of simulated time (:meth:`DepthOdometry.due`) the caller hands over the forward
   depth frame (:meth:`DepthOdometry.update_frame`). Its valid pixels become a base-frame cloud
   (measured servo angle, self-box and range crop, voxel downsampling), which kiss-icp registers
   against its local map. kiss-icp's initial guess is the filter's predicted motion since the last
   registered frame (leg odometry corrected by the estimated scale and gyro bias), not kiss-icp's
   own constant-velocity model, which fits a trotting robot badly.
3. Degenerate frames -- dropped by the driver, too few points, an ICP step no Go2 could make
   (speed or turn rate beyond the limits), or one the filter finds inconsistent (Mahalanobis gate) --
   are skipped: the estimate runs on leg odometry alone until the next good frame, and each is
   counted by reason. After a rejected step the kiss-icp map (which already absorbed the frame) is
   dropped and rebuilt from the next frame.
4. An EKF over the planar pose (x, y, yaw), the leg scale correction ``k`` and the gyro yaw-rate bias
   ``b`` takes the leg increments as its process model. Two more poses ride along: a clone of the
   pose at the last registered frame and the pose at which the current kiss-icp map was seeded.
   Each registered frame gives one 3-D measurement: kiss-icp's position *in its map* since the
   seed (map-anchored, so it does not accumulate step errors, and over a long baseline it also pins
   the heading) and kiss-icp's yaw *step* since the last frame (noise growing with the angle turned:
   under range noise ICP under-rotates in turns, where the gyro is better). ICP thus corrects the
   drifting IMU yaw and the leg scale error, and the filter learns both, so that the leg-only
   fallback during degenerate stretches drifts less. The filter runs at frame capture time
   (``frame_latency_s``); outputs add the newest leg increment.
5. At reasoning steps the caller may pass all four views (:meth:`DepthOdometry.update_views`):
   they are merged into one 360-degree base-frame cloud and registered as one denser frame.

The fused estimate is :attr:`DepthOdometry.odom_T_base` (4x4; planar part fused, height, roll and
pitch from the leg/IMU pose), the pose the dialogue monitor uses.
"""

from __future__ import annotations

import copy
import functools
import math
import time as _time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from talk2escape.config import OdometryConfig
from talk2escape.perception.pointcloud import (
    CloudParams,
    depth_to_body_cloud,
    transform_points,
    voxel_downsample,
)
from talk2escape.robot.interface import CameraFrame, DepthFrame, View

_LEG_HISTORY = 500  # leg poses kept for matching frames to their capture time
DEGENERATE_REASONS = ("dropped", "too_few_points", "jump", "inconsistent")


# ---- planar helpers ---------------------------------------------------------------------------------
def wrap(a: float) -> float:
    return math.remainder(a, math.tau)


def planar(T: np.ndarray) -> np.ndarray:
    """(x, y, yaw) of a 4x4 pose (yaw of the x axis projected on the ground plane)."""
    T = np.asarray(T, float)
    return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])


def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Planar pose of ``b`` in the frame of ``a`` (a^-1 * b)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2])])


def compose(a: np.ndarray, d: np.ndarray) -> np.ndarray:
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * d[0] - s * d[1], a[1] + s * d[0] + c * d[1], wrap(a[2] + d[2])])


def pose2d_to_matrix(p: np.ndarray, z: float = 0.0) -> np.ndarray:
    c, s = math.cos(p[2]), math.sin(p[2])
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [p[0], p[1], z]
    return T


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ---- results and counters ---------------------------------------------------------------------------
@dataclass
class FrameResult:
    """What happened to one frame."""

    time: float
    used: bool  # an ICP step was fused
    reason: str | None  # degenerate reason, or "seed" for the first frame of a (re)built map, or None
    points: int
    icp_ms: float | None
    icp_step: np.ndarray | None  # (dx, dy, dyaw) kiss-icp measured since the last registered frame


@dataclass
class OdometryStats:
    frames: int = 0  # frames handed in (views merged into one count as one)
    fused: int = 0  # ICP steps fused into the estimate
    seeds: int = 0  # frames that (re)started a kiss-icp map
    map_resets: int = 0  # kiss-icp maps dropped after a rejected step
    degenerate: dict[str, int] = field(default_factory=lambda: {r: 0 for r in DEGENERATE_REASONS})
    icp_ms: list[float] = field(default_factory=list)
    icp_cpu_ms: list[float] = field(default_factory=list)  # thread CPU time: independent of other load

    @property
    def degenerate_frames(self) -> int:
        return int(sum(self.degenerate.values()))

    def icp_ms_p50(self) -> float | None:
        return float(np.percentile(self.icp_ms, 50)) if self.icp_ms else None

    def icp_cpu_ms_p50(self) -> float | None:
        return float(np.percentile(self.icp_cpu_ms, 50)) if self.icp_cpu_ms else None


# ---- the filter -------------------------------------------------------------------------------------
class _PlanarEkf:
    """Error-state-free EKF over s = [px, py, yaw, k, b | clone (3) | map origin (3)].

    ``k`` corrects the leg translation (true = k * leg), ``b`` is the yaw-rate bias (rad/s). The clone
    is the pose at the last registered frame (for the relative ICP yaw step); the map origin is the
    pose at which the current kiss-icp map was seeded (for kiss-icp's map-anchored position).
    """

    N = 11
    POSE, CLONE, MAP = 0, 5, 8

    def __init__(self, cfg: OdometryConfig, pose: np.ndarray):
        self.cfg = cfg
        self.s = np.zeros(self.N)
        self.s[0:3], self.s[3] = pose, 1.0
        self.s[5:8] = self.s[8:11] = pose
        P = np.zeros((self.N, self.N))
        P[3, 3] = cfg.scale_prior ** 2 if cfg.estimate_leg_bias else 0.0
        P[4, 4] = cfg.bias_prior ** 2 if cfg.estimate_leg_bias else 0.0
        self.P = P

    def copy(self) -> _PlanarEkf:
        e = copy.copy(self)
        e.s, e.P = self.s.copy(), self.P.copy()
        return e

    @property
    def pose(self) -> np.ndarray:
        return self.s[0:3].copy()

    @property
    def x(self) -> np.ndarray:  # [px, py, yaw, k, b]
        return self.s[0:5]

    def predicted_pose(self, d_leg: np.ndarray, dt: float) -> list[float]:
        """The pose part of :meth:`predict` alone (no covariance): what the 500 Hz pose outputs need."""
        px, py, th, k, b = self.s[0:5]
        dx, dy, dth = d_leg
        c, s = math.cos(th), math.sin(th)
        ux, uy = k * dx, k * dy
        return [px + c * ux - s * uy, py + s * ux + c * uy, wrap(th + dth - b * dt)]

    def predict(self, d_leg: np.ndarray, dt: float) -> None:
        """Propagate with a leg increment (dx, dy, dyaw in the previous body frame) over ``dt`` s."""
        cfg = self.cfg
        px, py, th, k, b = self.s[0:5]
        dx, dy, dth = d_leg
        c, s = math.cos(th), math.sin(th)
        ux, uy = k * dx, k * dy
        self.s[0:3] = [px + c * ux - s * uy, py + s * ux + c * uy, wrap(th + dth - b * dt)]
        F = np.eye(self.N)
        F[0, 2], F[1, 2] = -s * ux - c * uy, c * ux - s * uy
        F[0, 3], F[1, 3] = c * dx - s * dy, s * dx + c * dy
        F[2, 4] = -dt
        G = np.zeros((self.N, 3))  # w.r.t. the leg increment's noise
        G[0, 0], G[0, 1], G[1, 0], G[1, 1] = c * k, -s * k, s * k, c * k
        G[2, 2] = 1.0
        st = cfg.leg_trans_noise * math.hypot(dx, dy) + 1e-4 * dt
        sy = cfg.leg_yaw_noise * abs(dth) + cfg.leg_yaw_rate_noise * math.sqrt(max(dt, 0.0)) + 1e-6
        P = F @ self.P @ F.T + G @ np.diag([st * st, st * st, sy * sy]) @ G.T
        if cfg.estimate_leg_bias:
            P[3, 3] += cfg.scale_walk ** 2 * dt
            P[4, 4] += cfg.bias_walk ** 2 * dt
        self.P = 0.5 * (P + P.T)

    def _between(self, ref: int) -> tuple[np.ndarray, np.ndarray]:
        """between(state[ref:ref+3], pose) and its Jacobian (3 x N)."""
        r = self.s[ref:ref + 3]
        cth, sth = math.cos(r[2]), math.sin(r[2])
        dpx, dpy = self.s[0] - r[0], self.s[1] - r[1]
        H = np.zeros((3, self.N))
        H[0, 0], H[0, 1], H[1, 0], H[1, 1] = cth, sth, -sth, cth
        H[0, ref], H[0, ref + 1], H[1, ref], H[1, ref + 1] = -cth, -sth, sth, -cth
        H[0, ref + 2] = -sth * dpx + cth * dpy
        H[1, ref + 2] = -cth * dpx - sth * dpy
        H[2, 2], H[2, ref + 2] = 1.0, -1.0
        return between(r, self.s[0:3]), H

    def predicted_step(self) -> np.ndarray:
        return between(self.s[5:8], self.s[0:3])

    def _measurement(self, z_map: np.ndarray, z_step: np.ndarray, travelled: float):
        """Position in the map frame (kiss-icp, since the seed) and the yaw step since the last frame."""
        cfg = self.cfg
        h_map, H_map = self._between(self.MAP)
        h_step, H_step = self._between(self.CLONE)
        h = np.array([h_map[0], h_map[1], h_step[2]])
        H = np.vstack([H_map[0:2], H_step[2:3]])
        z = np.array([z_map[0], z_map[1], z_step[2]])
        r = z - h
        r[2] = wrap(r[2])
        sp = cfg.icp_trans_floor + cfg.icp_trans_noise * travelled
        sy = cfg.icp_yaw_noise + cfg.icp_yaw_scale_noise * abs(z_step[2])
        R = np.diag([sp * sp, sp * sp, sy * sy])
        return r, H, R

    def mahalanobis(self, z_map: np.ndarray, z_step: np.ndarray, travelled: float) -> float:
        r, H, R = self._measurement(z_map, z_step, travelled)
        return float(r @ np.linalg.solve(H @ self.P @ H.T + R, r))

    def update(self, z_map: np.ndarray, z_step: np.ndarray, travelled: float) -> None:
        r, H, R = self._measurement(z_map, z_step, travelled)
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.s = self.s + K @ r
        for i in (2, 7, 10):
            self.s[i] = wrap(self.s[i])
        I_KH = np.eye(self.N) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T  # Joseph form
        self.P = 0.5 * (self.P + self.P.T)

    def _copy_pose_into(self, ref: int) -> None:
        self.s[ref:ref + 3] = self.s[0:3]
        P = self.P
        P[ref:ref + 3, :] = P[0:3, :]
        P[:, ref:ref + 3] = P[:, 0:3]
        self.P = 0.5 * (P + P.T)

    def clone(self) -> None:
        """Make the current pose the reference of the next yaw step."""
        self._copy_pose_into(self.CLONE)

    def set_map_origin(self) -> None:
        """A kiss-icp map is seeded here: its frame is the current pose."""
        self._copy_pose_into(self.MAP)


# ---- kiss-icp, registration and map update split ---------------------------------------------------
@dataclass
class _Proposal:
    pose: np.ndarray  # map <- frame, as kiss-icp registered it
    guess: np.ndarray  # the initial guess it started from
    map_points: np.ndarray  # the frame at the map's resolution, to add if the registration is accepted


@functools.cache
def gated_kiss_icp_class():
    """The class, built once on first use: kiss-icp is imported only when a map is made."""
    from kiss_icp.kiss_icp import KissICP
    from kiss_icp.voxelization import voxel_down_sample

    class GatedKissICP(KissICP):
        """``KissICP.register_frame`` in two halves: :meth:`propose` (deskew, voxelise, threshold, ICP)
        and :meth:`commit` (threshold, map, motion model). ``propose`` then ``commit`` is exactly
        ``register_frame``; in between the caller may reject the registration, which then leaves no
        trace in the map, the adaptive threshold or the motion model."""

        source_voxel_scale = 1.5  # kiss-icp's: the ICP source is voxelised at 1.5 x the map voxel

        def propose(self, frame: np.ndarray) -> _Proposal:
            frame = self.preprocessor.preprocess(frame, np.zeros(len(frame)), self.last_delta)
            voxel = self.config.mapping.voxel_size
            frame_downsample = voxel_down_sample(frame, voxel * 0.5)
            source = voxel_down_sample(frame_downsample, voxel * self.source_voxel_scale)
            sigma = self.adaptive_threshold.get_threshold()
            guess = self.last_pose @ self.last_delta
            pose = self.registration.align_points_to_map(points=source, voxel_map=self.local_map,
                                                         initial_guess=guess, max_correspondance_distance=3 * sigma,
                                                         kernel=sigma)
            return _Proposal(pose=pose, guess=guess, map_points=frame_downsample)

        def commit(self, p: _Proposal) -> None:
            self.adaptive_threshold.update_model_deviation(np.linalg.inv(p.guess) @ p.pose)
            self.local_map.update(p.map_points, p.pose)
            self.last_delta = np.linalg.inv(self.last_pose) @ p.pose
            self.last_pose = p.pose

    return GatedKissICP


# ---- the pipeline -----------------------------------------------------------------------------------
class DepthOdometry:
    """kiss-icp depth odometry fused with leg/IMU odometry into ``odom_T_base``.

    Typical loop (any robot)::

        odo = DepthOdometry(cfg.odometry)
        every tick:   odo.update_leg(leg_odom_T_base, t)        # from the locomotion estimator
        if odo.due(t): odo.update_frame(robot.grab_depth())      # forward view, >= 10 Hz
        pose = odo.odom_T_base
    """

    def __init__(self, cfg: OdometryConfig | None = None, initial_pose: np.ndarray | None = None):
        self.cfg = cfg or OdometryConfig()
        self.cloud_params = CloudParams(min_range=self.cfg.min_range, max_range=self.cfg.max_range,
                                        stride=self.cfg.stride, voxel_size=self.cfg.cloud_voxel,
                                        median=self.cfg.depth_median)
        self.stats = OdometryStats()
        self._initial = None if initial_pose is None else np.asarray(initial_pose, float)
        self._ekf: _PlanarEkf | None = None
        self._leg_T: np.ndarray | None = None  # newest leg/IMU pose, 4x4
        self._leg_time: float | None = None
        self._leg_at_prop: np.ndarray | None = None  # leg planar pose at the filter's time
        self._time_at_prop: float | None = None  # the filter's time: capture time of the last frame
        self._leg_hist: deque[tuple[float, np.ndarray]] = deque(maxlen=_LEG_HISTORY)  # (time, planar leg pose)
        self._icp = None
        self._icp_pose_prev: np.ndarray | None = None  # kiss-icp planar pose at the last registered frame
        self._icp_seed: np.ndarray | None = None  # kiss-icp planar pose when its map was seeded
        self._icp_travelled = 0.0  # m of ICP steps since the seed (the map-anchored pose's error grows with it)
        self._icp_time_prev: float | None = None
        self._rejected_in_row = 0  # consecutive rejected registrations against the current map
        self._last_attempt: float | None = None
        self._rng = np.random.default_rng(0)
        self._jitter_prev = np.eye(4)
        self.history: list[FrameResult] = []
        self.keep_history = False

    # ---- leg/IMU input ------------------------------------------------------------------------------
    def update_leg(self, leg_T_base: np.ndarray, time: float) -> None:
        """The leg/IMU odometry's current ``odom <- base`` pose (4x4) at ``time`` (s)."""
        leg_T_base = np.asarray(leg_T_base, float)
        if leg_T_base.shape != (4, 4):
            raise ValueError(f"leg pose: expected a 4x4 matrix, got shape {leg_T_base.shape}")
        self._leg_T, self._leg_time = leg_T_base.copy(), float(time)
        self._leg_hist.append((float(time), planar(leg_T_base)))
        if self._ekf is None:
            start = planar(leg_T_base) if self._initial is None else (
                planar(self._initial) if self._initial.shape == (4, 4) else self._initial[:3].astype(float))
            self._ekf = _PlanarEkf(self.cfg, start)
            self._leg_at_prop, self._time_at_prop = planar(leg_T_base), float(time)

    def _leg_at(self, t: float) -> np.ndarray:
        """Leg planar pose at time ``t``, interpolated in the recent history (clamped at its ends)."""
        hist = self._leg_hist
        if t >= hist[-1][0]:
            return hist[-1][1]
        if t <= hist[0][0]:
            return hist[0][1]
        for (t0, p0), (t1, p1) in zip(reversed(list(hist)[:-1]), reversed(list(hist)[1:])):
            if t0 <= t <= t1:
                a = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
                return compose(p0, a * between(p0, p1))
        return hist[-1][1]

    def _propagate(self, t: float | None = None) -> None:
        """Move the filter to time ``t`` (default: the newest leg pose) with the leg increment."""
        if self._ekf is None:
            raise RuntimeError("DepthOdometry: call update_leg(pose, time) before anything else")
        t = self._leg_time if t is None else float(t)
        if t < self._time_at_prop:  # never backwards (a frame older than the last one)
            return
        leg = self._leg_at(t)
        d = between(self._leg_at_prop, leg)
        self._ekf.predict(d, t - self._time_at_prop)
        self._leg_at_prop, self._time_at_prop = leg, t

    def _now(self) -> _PlanarEkf:
        """The filter predicted from its time (the last frame's capture) to the newest leg pose."""
        if self._ekf is None:
            raise RuntimeError("DepthOdometry: call update_leg(pose, time) before anything else")
        ekf = self._ekf.copy()
        leg = planar(self._leg_T)
        ekf.predict(between(self._leg_at_prop, leg), max(self._leg_time - self._time_at_prop, 0.0))
        return ekf

    # ---- outputs ------------------------------------------------------------------------------------
    @property
    def pose2d(self) -> np.ndarray:
        """Fused (x, y, yaw) in the odometry frame, now (the newest leg pose)."""
        if self._ekf is None:
            raise RuntimeError("DepthOdometry: call update_leg(pose, time) before anything else")
        # the state part of _now() only: the covariance prediction is not needed for the pose
        leg = planar(self._leg_T)
        return np.array(self._ekf.predicted_pose(between(self._leg_at_prop, leg),
                                                 max(self._leg_time - self._time_at_prop, 0.0)))

    @property
    def odom_T_base(self) -> np.ndarray:
        """Fused ``odom <- base`` (4x4): planar x, y, yaw fused; z, roll, pitch from the leg/IMU pose."""
        p = self.pose2d
        L = self._leg_T
        T = np.eye(4)
        T[:3, :3] = _rz(p[2]) @ _rz(-planar(L)[2]) @ L[:3, :3]
        T[:3, 3] = [p[0], p[1], L[2, 3]]
        return T

    @property
    def covariance(self) -> np.ndarray:
        """3x3 covariance of the fused (x, y, yaw), now."""
        return self._now().P[:3, :3].copy()

    @property
    def leg_scale(self) -> float:
        """Estimated correction factor of the leg translation (true = k * leg)."""
        return float(self._ekf.x[3]) if self._ekf is not None else 1.0

    @property
    def yaw_rate_bias(self) -> float:
        """Estimated yaw-rate bias of the leg/IMU odometry, rad/s."""
        return float(self._ekf.x[4]) if self._ekf is not None else 0.0

    # ---- frames -------------------------------------------------------------------------------------
    def due(self, time: float) -> bool:
        """Whether a forward frame should be registered at ``time`` (``rate_hz`` of simulated time)."""
        return self._last_attempt is None or time - self._last_attempt >= 1.0 / self.cfg.rate_hz - 1e-9

    def body_cloud(self, frame: CameraFrame | DepthFrame) -> np.ndarray:
        """The frame's base-frame cloud: median, ranges, self box, voxels (floor kept; the obstacle
        check reads the same cloud)."""
        return depth_to_body_cloud(frame.depth, frame.intrinsics, frame.servo_angle, self.cloud_params)

    def cloud_from_frame(self, frame: CameraFrame | DepthFrame) -> np.ndarray:
        """The frame's base-frame cloud, self box, ranges and (with ``floor_clearance``) the floor removed."""
        return self.remove_floor(self.body_cloud(frame))

    def remove_floor(self, points_body: np.ndarray) -> np.ndarray:
        """Drop points within ``floor_clearance`` of the floor. The floor is a featureless plane: it only
        pins height, roll and pitch and, under range noise, drags ICP toward zero motion. The test is
        made in a gravity-aligned frame (leg/IMU roll and pitch, base height from the leg pose) so the
        body's pitching while trotting does not lift far floor points above the cut."""
        if self.cfg.floor_clearance is None or self._leg_T is None or len(points_body) == 0:
            return points_body
        L = self._leg_T
        tilt = _rz(-planar(L)[2]) @ L[:3, :3]  # level <- base (roll and pitch only)
        z = points_body @ tilt[2]  # height relative to the base origin, gravity-aligned
        return points_body[z >= -L[2, 3] + self.cfg.floor_clearance]

    def update_frame(self, frame: CameraFrame | DepthFrame) -> FrameResult:
        """Register one depth frame (normally the forward view) and fuse the ICP step."""
        if frame.dropped:
            return self._degenerate(frame.time, "dropped", 0)
        return self.update_cloud(self.cloud_from_frame(frame), frame.time)

    def update_views(self, views: Sequence[View]) -> FrameResult:
        """All four views of a sweep as one denser 360-degree frame, expressed in the base frame of the
        last view through each view's ``base_pose_odom`` (the robot barely moves during a sweep)."""
        good = [v for v in views if not v.frame.dropped]
        if not good:
            return self._degenerate(views[-1].time if views else 0.0, "dropped", 0)
        ref_inv = np.linalg.inv(good[-1].base_pose_odom)
        clouds = [transform_points(ref_inv @ v.base_pose_odom, self.cloud_from_frame(v.frame)) for v in good]
        cloud = voxel_downsample(np.concatenate(clouds), self.cfg.cloud_voxel)
        return self.update_cloud(cloud, good[-1].time)

    def update_cloud(self, points_body: np.ndarray, time: float) -> FrameResult:
        """Register a base-frame cloud (N, 3) taken at ``time`` and fuse the ICP step."""
        self.stats.frames += 1
        self._last_attempt = float(time)
        # the filter moves to the frame's capture time; the newest leg increment is added on output
        self._propagate(float(time) - self.cfg.frame_latency_s)
        points_body = np.ascontiguousarray(points_body, dtype=np.float64)
        n = len(points_body)
        if n < self.cfg.min_points:
            return self._degenerate(time, "too_few_points", n)
        if self._icp is None:
            self._icp = self._new_icp()
        seeding = self._icp_pose_prev is None
        # kiss-icp sees the cloud in a frame F turned and shifted at random (F <- base, known): its voxel
        # grids are axis-aligned in the frame it is handed, and a grid fixed to the sensor makes
        # point-to-point ICP stick to zero motion (most visibly under-rotating in turns)
        jitter = self._grid_jitter()
        if not seeding:
            # initial guess: the filter's predicted motion since the last registered frame
            guess = pose2d_to_matrix(self._ekf.predicted_step())
            self._icp.last_delta = self._jitter_prev @ guess @ np.linalg.inv(jitter)
        t0, c0 = _time.perf_counter(), _time.thread_time()
        proposal = self._icp.propose(transform_points(jitter, points_body))  # the map is not touched yet
        ms = (_time.perf_counter() - t0) * 1e3
        self.stats.icp_ms.append(ms)
        self.stats.icp_cpu_ms.append((_time.thread_time() - c0) * 1e3)
        icp_pose = planar(proposal.pose @ jitter)  # map <- F <- base
        if seeding:
            self._icp.commit(proposal)
            self._jitter_prev = jitter
            self._icp_pose_prev, self._icp_time_prev = icp_pose, float(time)
            self._icp_seed, self._icp_travelled = icp_pose, 0.0
            self._ekf.clone()
            self._ekf.set_map_origin()
            self.stats.seeds += 1
            return self._result(time, False, "seed", n, ms, None)
        z = between(self._icp_pose_prev, icp_pose)
        dt = max(float(time) - self._icp_time_prev, 1e-3)
        reason = None
        if math.hypot(z[0], z[1]) > self.cfg.max_speed * dt or abs(z[2]) > self.cfg.max_yaw_rate * dt:
            reason = "jump"
        z_map = between(self._icp_seed, icp_pose)  # kiss-icp's map-anchored pose since the seed
        travelled = self._icp_travelled + math.hypot(z[0], z[1])
        if reason is None and self._ekf.mahalanobis(z_map, z, travelled) > self.cfg.gate_chi2:
            reason = "inconsistent"
        if reason is not None:
            # the frame stays out of the map, so the map-anchored position survives one bad registration;
            # a run of them means the map itself is wrong: start a fresh one
            self._rejected_in_row += 1
            if self._rejected_in_row >= self.cfg.reset_after_rejections:
                self._icp, self._icp_pose_prev, self._rejected_in_row = None, None, 0
                self.stats.map_resets += 1
            return self._degenerate(time, reason, n, ms, z)
        self._icp.commit(proposal)
        self._jitter_prev = jitter
        self._rejected_in_row = 0
        self._ekf.update(z_map, z, travelled)
        self._ekf.clone()
        self._icp_travelled = travelled
        if travelled >= self.cfg.reanchor_distance:
            # bound the growth of the map-anchored position's noise on long runs: re-reference it here
            self._icp_seed, self._icp_travelled = icp_pose, 0.0
            self._ekf.set_map_origin()
        self._icp_pose_prev, self._icp_time_prev = icp_pose, float(time)
        self.stats.fused += 1
        return self._result(time, True, None, n, ms, z)

    # ---- internals ----------------------------------------------------------------------------------
    def _grid_jitter(self) -> np.ndarray:
        if not self.cfg.grid_jitter:
            return np.eye(4)
        v = self.cfg.voxel_size
        return pose2d_to_matrix(np.array([self._rng.uniform(-v, v), self._rng.uniform(-v, v),
                                          self._rng.uniform(-math.pi, math.pi)]), z=self._rng.uniform(-v, v))

    def _new_icp(self):
        from kiss_icp.config import KISSConfig

        c = self.cfg
        kc = KISSConfig()
        kc.data.deskew = False  # a global-shutter-like depth frame, not a spinning lidar
        kc.data.min_range = 0.0  # ranges are cropped from the optical centre already
        kc.data.max_range = c.max_range + 1.0  # points are range-cropped already; the map keeps a margin
        kc.mapping.voxel_size = c.voxel_size
        kc.mapping.max_points_per_voxel = c.max_points_per_voxel
        kc.adaptive_threshold.initial_threshold = c.initial_threshold
        kc.adaptive_threshold.min_motion_th = c.min_motion_th
        kc.adaptive_threshold.fixed_threshold = c.fixed_threshold
        kc.registration.max_num_iterations = c.max_iterations
        kc.registration.convergence_criterion = c.convergence
        kc.registration.max_num_threads = c.threads
        icp = gated_kiss_icp_class()(kc)
        icp.source_voxel_scale = c.source_voxel_scale
        return icp

    def _degenerate(self, time: float, reason: str, n: int, ms: float | None = None, z=None) -> FrameResult:
        if reason == "dropped":
            self.stats.frames += 1
            self._last_attempt = float(time)
        self.stats.degenerate[reason] += 1
        return self._result(time, False, reason, n, ms, z)

    def _result(self, time, used, reason, n, ms, z) -> FrameResult:
        r = FrameResult(time=float(time), used=used, reason=reason, points=int(n), icp_ms=ms, icp_step=z)
        if self.keep_history:
            self.history.append(r)
        return r
