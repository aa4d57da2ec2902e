"""``t2e bench odometry``: leg-only vs kiss-icp-fused odometry on the corridor route, under faults.

The robot *walks*: the convex-MPC :class:`~talk2escape.control.locomotion.LocomotionController`
runs every 500 Hz tick through the robot interface, and the route (:data:`CorridorWorld.route`, 10.1
m down the corridor and left into room A) is driven by a simple pure-pursuit velocity command computed
from the *estimated* (fused) pose -- a stand-in until the point-to-point tracker replaces it; it never
sees ground truth. The depth odometry gets the locomotion estimator's pose (leg kinematics + IMU,
:class:`~talk2escape.control.estimation.KalmanEstimator`) every tick and a forward depth frame at
``odometry.rate_hz`` of simulated time.

Metrics, both against MuJoCo ground truth, from the moment the odometry starts (after the robot has
stood for ``STAND_S``) to the end of the run (the robot has stopped at the last waypoint):

* ``distance_m``: ground-truth planar path length.
* ``drift_pct``: final planar position error / distance, percent; ``yaw_err_deg``: final |yaw error|.
  ``leg_only`` is the locomotion estimator's own pose (what the robot would have without vision),
  ``fused`` is :attr:`DepthOdometry.odom_T_base`. Each is compared in its own start frame, i.e. the
  estimate and the truth are both expressed relative to their pose at the start.
* ``degenerate_frames``: frames that fell back to leg odometry (dropped, too few points, impossible
  jump, inconsistent step); ``icp_ms_p50``: median wall time of one ``KissICP.register_frame``;
  ``icp_cpu_ms_p50``: the same in CPU time of the registering thread (unaffected by other load).
* ``faults``: the preset and seed (``field`` by default).
"""

from __future__ import annotations

import math
import time

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.perception.depth_odometry import (
    DepthOdometry,
    between,
    compose,
    planar,
    wrap,
)

STAND_S = 1.0  # s standing before the odometry starts (the controller settles)
SETTLE_S = 1.0  # s standing after arrival before the final pose is taken
CRUISE = 0.45  # m/s
LOOKAHEAD = 0.5  # m
GOAL_TOL = 0.12  # m (estimated pose)
TIMEOUT_S = 70.0  # s of simulated walking before the run is called off
FALL_HEIGHT = 0.15


class BenchUnavailable(RuntimeError):
    pass


def _controller_class():
    try:
        from talk2escape.control.locomotion import LocomotionController
    except ImportError as exc:  # the locomotion layer is not there (yet)
        raise BenchUnavailable(
            f"t2e bench odometry needs talk2escape.control.locomotion.LocomotionController to walk the route "
            f"({exc}); the benchmark never moves the robot kinematically") from None
    return LocomotionController


def pure_pursuit(pose: np.ndarray, path: np.ndarray, seg: int, lookahead: float = LOOKAHEAD,
                 cruise: float = CRUISE) -> tuple[tuple[float, float, float], int, float]:
    """Velocity command (vx, vy, wz) toward the lookahead point on a polyline; returns the command,
    the (monotone) current segment and the distance left to the end of the path."""
    p = pose[:2]
    # advance the segment once the robot is past the end of the current one
    while seg < len(path) - 2:
        a, b = path[seg], path[seg + 1]
        ab = b - a
        if np.dot(p - a, ab) / np.dot(ab, ab) >= 1.0 or np.linalg.norm(p - b) < lookahead:
            seg += 1
        else:
            break
    a, b = path[seg], path[seg + 1]
    ab = b - a
    s = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    closest = a + s * ab
    remaining = float(np.linalg.norm(b - closest) + sum(np.linalg.norm(path[i + 1] - path[i])
                                                        for i in range(seg + 1, len(path) - 1)))
    # lookahead point along the path
    target, left, q, i = None, lookahead, closest, seg
    while target is None:
        nxt = path[i + 1]
        d = float(np.linalg.norm(nxt - q))
        if d >= left or i == len(path) - 2:
            target = q + (nxt - q) * (min(left, d) / d if d > 0 else 0.0)
        else:
            left -= d
            q, i = nxt, i + 1
    local = between(pose, np.array([target[0], target[1], 0.0]))
    alpha = math.atan2(local[1], local[0])
    dist = math.hypot(local[0], local[1])
    speed = min(cruise, 0.8 * remaining + 0.05) * max(0.0, math.cos(alpha)) ** 2
    wz = 2.0 * speed * math.sin(alpha) / max(dist, 1e-3) if abs(alpha) < math.radians(60) else 1.2 * math.copysign(1, alpha)
    return (speed, 0.0, float(np.clip(wz, -1.2, 1.2))), seg, remaining


def _matrix(pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = pos
    return T


def _errors(est0: np.ndarray, est1: np.ndarray, gt0: np.ndarray, gt1: np.ndarray, distance: float) -> dict:
    e, g = between(est0, est1), between(gt0, gt1)
    return {"drift_pct": round(100.0 * math.hypot(e[0] - g[0], e[1] - g[1]) / max(distance, 1e-9), 3),
            "yaw_err_deg": round(abs(math.degrees(wrap(e[2] - g[2]))), 3)}


def run_odometry_bench(cfg: RunConfig, details: bool = False) -> dict:
    from talk2escape.sim.robot import SimGo2
    from talk2escape.sim.faults import resolve_faults
    from talk2escape.sim.worlds.corridor import CorridorWorld

    Controller = _controller_class()
    world = CorridorWorld()
    cfg = cfg.model_copy(deep=True)
    cfg.world.name = world.name
    cfg.robot.start = "standing"
    sim = SimGo2(cfg, world=world)
    ctrl = Controller(cfg.locomotion, dt=sim.dt)
    faults = resolve_faults(cfg.faults, cfg.seed)
    if cfg.odometry.frame_latency_s == 0.0:
        # SimGo2 stamps a frame when it is grabbed, not when it was "captured" (camera latency earlier);
        # a RealSense driver stamps capture time, which is what the odometry expects
        cfg.odometry.frame_latency_s = faults.camera_latency_s
    path = np.array([(world.spawn.x, world.spawn.y)] + [tuple(w) for w in world.route], float)

    def step() -> None:
        sim.write_command(ctrl.update(sim.read_state()))
        sim.step()

    for _ in range(round(STAND_S / sim.dt)):
        step()
    est = ctrl.estimate
    leg0 = planar(_matrix(est.pos, est.R))
    gt0 = planar(sim.ground_truth().matrix())
    odo = DepthOdometry(cfg.odometry)
    odo.keep_history = details
    odo.update_leg(_matrix(est.pos, est.R), sim.time)
    odo.update_frame(sim.grab_depth())  # seeds the kiss-icp map while standing
    fused0 = odo.pose2d

    # pure pursuit runs in the fused odometry frame: the route is given relative to the spawn pose
    spawn = np.array([world.spawn.x, world.spawn.y, world.spawn.yaw])
    path_odom = np.array([_to_frame(spawn, fused0, p) for p in path])
    seg, arrived_at, t_walk0 = 0, None, sim.time
    distance, last_xy = 0.0, gt0[:2].copy()
    falls, fallen = 0, False
    plan_every = max(1, round(0.05 / sim.dt))  # 20 Hz command updates
    wall0, cpu0 = time.perf_counter(), time.process_time()
    k = 0
    while True:
        est = ctrl.estimate
        odo.update_leg(_matrix(est.pos, est.R), sim.time)
        if odo.due(sim.time):
            odo.update_frame(sim.grab_depth())
        if k % plan_every == 0:
            if arrived_at is None:
                cmd, seg, remaining = pure_pursuit(odo.pose2d, path_odom, seg)
                if remaining < GOAL_TOL:
                    arrived_at = sim.time
                    cmd = (0.0, 0.0, 0.0)
                ctrl.set_command(*cmd)
            gt = sim.ground_truth()
            distance += float(np.linalg.norm(gt.pos[:2] - last_xy))
            last_xy = gt.pos[:2].copy()
            down = gt.pos[2] < FALL_HEIGHT or abs(gt.rpy[0]) > 0.8 or abs(gt.rpy[1]) > 0.8
            falls += int(down and not fallen)
            fallen = down
        if arrived_at is not None and sim.time - arrived_at >= SETTLE_S:
            break
        if sim.time - t_walk0 > TIMEOUT_S or fallen:
            break
        step()
        k += 1
    gt = sim.ground_truth()
    distance += float(np.linalg.norm(gt.pos[:2] - last_xy))
    est = ctrl.estimate
    odo.update_leg(_matrix(est.pos, est.R), sim.time)
    gt1 = planar(gt.matrix())
    p50 = odo.stats.icp_ms_p50()
    result = {
        "distance_m": round(distance, 3),
        "leg_only": _errors(leg0, planar(_matrix(est.pos, est.R)), gt0, gt1, distance),
        "fused": _errors(fused0, odo.pose2d, gt0, gt1, distance),
        "degenerate_frames": odo.stats.degenerate_frames,
        "icp_ms_p50": round(p50, 2) if p50 is not None else None,
        # CPU time of the registering thread: what one frame costs regardless of the machine's other load
        "icp_cpu_ms_p50": round(odo.stats.icp_cpu_ms_p50(), 2) if odo.stats.icp_cpu_ms else None,
        "faults": {"preset": faults.preset, "seed": faults.seed},
    }
    if details:
        icp_only = fused0.copy()  # kiss-icp's own steps composed (diagnostic; valid without map resets)
        for r in odo.history:
            if r.used:
                icp_only = compose(icp_only, r.icp_step)
        result["details"] = {
            "icp_only": _errors(fused0, icp_only, gt0, gt1, distance),
            "arrived": arrived_at is not None, "falls": falls, "sim_time_s": round(sim.time, 2),
            "wall_time_s": round(time.perf_counter() - wall0, 1), "cpu_time_s": round(time.process_time() - cpu0, 1),
            "frames": odo.stats.frames,
            "fused_steps": odo.stats.fused, "degenerate": odo.stats.degenerate, "map_resets": odo.stats.map_resets,
            "leg_scale_estimate": round(odo.leg_scale, 4),
            "yaw_rate_bias_estimate_dps": round(math.degrees(odo.yaw_rate_bias), 4),
            "injected": {"leg_odom_scale_error": faults.leg_odom_scale_error,
                         "yaw_bias_dps_final": round(math.degrees(sim.faults.yaw_bias), 4) if sim.faults else 0.0,
                         "slip_events": sim.faults.stats.slip_events if sim.faults else 0,
                         "pushes": sim.faults.stats.pushes if sim.faults else 0,
                         "dropped_frames": sim.faults.stats.dropped_frames if sim.faults else 0},
            "final_gt": [round(float(v), 3) for v in gt1],
            "route_driver": f"pure pursuit on the fused estimate (lookahead {LOOKAHEAD:.2f} m, {CRUISE:.2f} m/s)",
        }
    sim.close()
    return result


def _to_frame(start_world: np.ndarray, est0: np.ndarray, p_world) -> np.ndarray:
    """A route point (world) in the estimate's frame, given the start pose in both frames."""
    local = between(start_world, np.array([p_world[0], p_world[1], 0.0]))
    c, s = math.cos(est0[2]), math.sin(est0[2])
    return np.array([est0[0] + c * local[0] - s * local[1], est0[1] + s * local[0] + c * local[1]])
