"""Goto benchmark: random reachable targets in an open room, faults ``mild``, ground-truth success."""

from __future__ import annotations

import time

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.navigation.stack import RobotStack
from talk2escape.perception.depth_odometry import planar, pose2d_to_matrix
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.worlds.base import OpenRoom, random_targets

SUCCESS_RADIUS = 0.25
FALL_HEIGHT = 0.15


def run_goto_bench(cfg: RunConfig, targets: int = 20, timeout_s: float = 25.0, progress=None) -> dict:
    cfg = cfg.with_overrides({"world.name": "open_room"})
    robot = SimGo2(cfg, world=OpenRoom())
    stack = RobotStack(robot, cfg)
    stack.run_for(1.0)
    results, falls = [], 0
    wall0 = time.perf_counter()
    sim0 = robot.time
    for i, tgt in enumerate(random_targets(targets, cfg.seed)):
        # A target is handed over as the navigation layer does: seen from where the robot is now.
        # Its world position is fixed; the odometry-frame goal is the same offset from the current
        # estimate (so the benchmark measures the tracker plus odometry over one leg, as a
        # waypoint from fresh views would, not the drift accumulated over all previous targets).
        gt = robot.ground_truth()
        world_T_odom = pose2d_to_matrix(np.array([gt.pos[0], gt.pos[1], gt.yaw])) @ np.linalg.inv(pose2d_to_matrix(planar(stack.odom_T_base)))
        t_odom = (np.linalg.inv(world_T_odom) @ np.array([tgt[0], tgt[1], 0.0, 1.0]))[:2]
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
        est_w = (world_T_odom @ stack.odom_T_base)[:2, 3]  # estimate error accumulated over this leg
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
