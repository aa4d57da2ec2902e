"""Goto benchmark: random reachable targets in an open room, faults ``mild``, ground-truth success."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from talk2escape.config import RunConfig
from talk2escape.navigation.stack import RobotStack
from talk2escape.perception.depth_odometry import planar
from talk2escape.robot.sim import SimGo2
from talk2escape.sim.worlds import register_world
from talk2escape.sim.worlds.base import Pose2D, add_box, add_floor, add_lights

SUCCESS_RADIUS = 0.25
FALL_HEIGHT = 0.15


@dataclass
class OpenRoom:
    """An empty 8 m x 8 m room: walls only (they give the depth odometry something to see)."""

    name: str = "open_room"
    half: float = 4.0
    spawn: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))

    def add_to(self, spec: mujoco.MjSpec) -> None:
        add_floor(spec)
        add_lights(spec, [(0, 0, 3.0), (2.5, 2.5, 3.0), (-2.5, -2.5, 3.0), (2.5, -2.5, 3.0), (-2.5, 2.5, 3.0)])
        h = self.half
        colours = [(0.85, 0.8, 0.7, 1), (0.7, 0.8, 0.85, 1), (0.8, 0.85, 0.7, 1), (0.85, 0.7, 0.75, 1)]
        for i, (pos, size) in enumerate([((h, 0, 1.2), (0.05, h, 1.2)), ((-h, 0, 1.2), (0.05, h, 1.2)),
                                         ((0, h, 1.2), (h, 0.05, 1.2)), ((0, -h, 1.2), (h, 0.05, 1.2))]):
            add_box(spec.worldbody, "wall", i, pos=pos, half=size, rgba=colours[i])
        # a few pillars break the symmetry of the room for the odometry
        for i, (x, y) in enumerate([(3.2, 3.2), (-3.2, 2.6), (2.4, -3.3)]):
            add_box(spec.worldbody, "pillar", i, pos=(x, y, 0.6), half=(0.15, 0.15, 0.6), rgba=(0.4, 0.4, 0.45, 1))


register_world("open_room", lambda cfg: OpenRoom())


def _world_T(x: float, y: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = [x, y]
    return T


def random_targets(n: int, seed: int, half: float = 4.0, margin: float = 0.9, min_d: float = 1.0,
                   max_d: float = 4.0) -> list[np.ndarray]:
    """A chain of targets, each 1-4 m from the previous one, inside the room's free area."""
    rng = np.random.default_rng(seed)
    pts, cur = [], np.zeros(2)
    lim = half - margin
    while len(pts) < n:
        d, a = rng.uniform(min_d, max_d), rng.uniform(-math.pi, math.pi)
        p = cur + d * np.array([math.cos(a), math.sin(a)])
        if np.all(np.abs(p) <= lim):
            pts.append(p)
            cur = p
    return pts


def run_goto_bench(cfg: RunConfig, targets: int = 20, timeout_s: float = 25.0, progress=None) -> dict:
    cfg = cfg.with_overrides({"world.name": "open_room"})
    robot = SimGo2(cfg, world=OpenRoom())
    stack = RobotStack(robot, cfg)
    stack.run_for(1.0)
    gt0 = robot.ground_truth()
    world_T_odom = _world_T(gt0.pos[0], gt0.pos[1], gt0.yaw) @ np.linalg.inv(_world_T(*planar(stack.odom_T_base)))
    odom_T_world = np.linalg.inv(world_T_odom)
    results, falls = [], 0
    wall0 = time.perf_counter()
    sim0 = robot.time
    for i, tgt in enumerate(random_targets(targets, cfg.seed)):
        t_odom = (odom_T_world @ np.array([tgt[0], tgt[1], 0.0, 1.0]))[:2]
        stack.go_to(*t_odom)
        t0 = robot.time
        fell = False
        while robot.time - t0 < timeout_s and not stack.arrived:
            stack.tick()
            gt = robot.ground_truth()
            if gt.pos[2] < FALL_HEIGHT or max(abs(gt.rpy[0]), abs(gt.rpy[1])) > 0.8:
                fell = True
                break
        stack.hold()
        stack.run_for(0.5)  # settle: success is judged standing still
        err = float(np.linalg.norm(robot.ground_truth().pos[:2] - tgt))
        est_w = (world_T_odom @ stack.odom_T_base)[:2, 3]
        est_err = float(np.linalg.norm(est_w - robot.ground_truth().pos[:2]))
        results.append({"target": tgt.round(3).tolist(), "time_s": robot.time - t0, "final_err_m": err,
                        "estimate_err_m": est_err,
                        "success": bool(err <= SUCCESS_RADIUS and not fell), "fell": fell})
        if progress:
            progress(f"target {i + 1}/{targets}: err {err:.2f} m (estimate off by {est_err:.2f} m) "
                     f"in {robot.time - t0:.1f} s")
        if fell:
            falls += 1
            break  # a fallen robot cannot go on; the remaining targets count as failures
    n_ok = sum(r["success"] for r in results)
    robot.close()
    return {
        "targets": targets,
        "success_rate": round(n_ok / targets, 3),
        "mean_time_s": round(float(np.mean([r["time_s"] for r in results])), 2),
        "mean_final_err_m": round(float(np.mean([r["final_err_m"] for r in results])), 3),
        "mean_estimate_err_m": round(float(np.mean([r["estimate_err_m"] for r in results])), 3),
        "falls": falls,
        "faults": cfg.faults.preset,
        "estimator": cfg.locomotion.estimator,
        "depth_odometry": cfg.navigation.depth_odometry,
        "real_time_factor": round((robot.time - sim0) / (time.perf_counter() - wall0), 2),
        "per_target": results,
    }
