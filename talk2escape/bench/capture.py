"""Capture benchmark: wall time of rendering the four views of one sweep."""

from __future__ import annotations

import time

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.robot.capture import capture_views
from talk2escape.robot.interface import CameraFrame
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.camera import render_backend


class _TimedRobot:
    """Wraps a robot to time grab_frame (rendering) separately from the simulated servo travel."""

    def __init__(self, robot: SimGo2):
        self._robot = robot
        self.render_s = 0.0

    def __getattr__(self, name):
        return getattr(self._robot, name)

    def grab_frame(self) -> CameraFrame:
        t = time.perf_counter()
        frame = self._robot.grab_frame()
        self.render_s += time.perf_counter() - t
        return frame


def run_capture_bench(cfg: RunConfig, captures: int = 20) -> dict:
    robot = SimGo2(cfg)
    robot.grab_frame()  # GL context creation and shader compilation are not part of a capture
    timed = _TimedRobot(robot)
    wall, sim_s, sweep_wall = [], [], []
    for _ in range(captures):
        timed.render_s = 0.0
        t_sim, t_wall = robot.time, time.perf_counter()
        views = capture_views(timed, cfg.servo, np.eye(4))
        sweep_wall.append(time.perf_counter() - t_wall)
        wall.append(timed.render_s)
        sim_s.append(robot.time - t_sim)
    robot.close()
    ms = np.array(wall) * 1e3
    return {
        "views": len(views),
        "width": cfg.camera.width,
        "height": cfg.camera.height,
        "captures": captures,
        "capture_wall_ms_p50": round(float(np.percentile(ms, 50)), 2),
        "capture_wall_ms_p90": round(float(np.percentile(ms, 90)), 2),
        "per_view_ms_p50": round(float(np.percentile(ms, 50)) / len(views), 2),
        "sweep_sim_s_mean": round(float(np.mean(sim_s)), 3),
        "sweep_wall_s_mean_incl_physics": round(float(np.mean(sweep_wall)), 3),
        "render_backend": render_backend(),
        "shadows": cfg.camera.shadows,
    }
