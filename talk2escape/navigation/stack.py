"""Everything below the MLLM that runs on the robot at 500 Hz: locomotion (with its leg/IMU
estimator), depth odometry fused into the pose estimate, and the point-to-point tracker.

Robot-agnostic: it only talks to the :class:`~talk2escape.robot.interface.Robot` ports, so the
same stack drives the MuJoCo Go2 and the real one.
"""

from __future__ import annotations

import math

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.control.locomotion import LocomotionController
from talk2escape.control.tracker import PointToPointTracker, TrackerStatus
from talk2escape.perception.depth_odometry import DepthOdometry, planar
from talk2escape.robot.interface import LowCmd, LowState, Robot, grab_depth

FRONT_TOLERANCE = math.radians(3.0)  # the camera counts as looking forward within this


class RobotStack:
    """Locomotion + odometry + tracker behind one ``control_tick``; ``tick`` also steps the robot."""

    def __init__(self, robot: Robot, cfg: RunConfig, loco=None):
        self.robot = robot
        self.cfg = cfg
        # our MPC by default; `t2e deploy --mode sport` hands in the Go2's own sport service instead
        self.loco = loco if loco is not None else LocomotionController(cfg.locomotion, robot.dt)
        self.odometry = DepthOdometry(cfg.odometry) if cfg.navigation.depth_odometry else None
        self.tracker_every = cfg.tracker.control_every_ticks
        self.tracker = PointToPointTracker(cfg.tracker, robot.dt * self.tracker_every)
        self._ticks = 0
        self.sweeping = False  # the camera is busy with a four-view sweep: no odometry frames
        self._path: list[np.ndarray] = []  # corners still ahead when following a path
        self.frames_used = 0
        self._leg_T = np.eye(4)

    # ---- pose ---------------------------------------------------------------------------------
    @property
    def leg_T_base(self) -> np.ndarray:
        """Leg/IMU odometry pose (odom <- base) from the locomotion estimator."""
        return self._leg_T

    @property
    def odom_T_base(self) -> np.ndarray:
        """The fused pose estimate (leg/IMU odometry alone when depth odometry is off)."""
        return self.odometry.odom_T_base if self.odometry is not None and self.odometry._ekf is not None else self._leg_T

    @property
    def pose2d(self) -> np.ndarray:
        return planar(self.odom_T_base)

    # ---- the 500 Hz tick ----------------------------------------------------------------------
    def control_tick(self, state: LowState) -> LowCmd:
        cmd = self.loco.update(state)
        est = self.loco.estimate
        if est is not None:
            T = np.eye(4)
            T[:3, :3] = est.R
            T[:3, 3] = est.pos
            self._leg_T = T
        if self.odometry is not None:
            self.odometry.update_leg(self._leg_T, state.time)
            if not self.sweeping and self.odometry.due(state.time):
                servo = self.robot.read_servo()
                if abs(servo.angle) < FRONT_TOLERANCE:
                    frame = grab_depth(self.robot)  # the depth stream alone where the robot has one
                    self.frames_used += 1
                    if frame.dropped:
                        self.odometry.update_frame(frame)
                    else:
                        cloud = self.odometry.body_cloud(frame)  # one cloud for odometry and obstacles
                        self.odometry.update_cloud(self.odometry.remove_floor(cloud), frame.time)
                        self.tracker.update_obstacles(cloud)
        self._ticks += 1
        if self.sweeping:
            self.loco.set_command(0.0, 0.0, 0.0)
        elif (self._ticks - 1) % self.tracker_every == 0:  # the tracker runs at its own, lower rate
            pose = self.pose2d
            to_corner = np.linalg.norm(pose[:2] - self._current) if self._path else math.inf
            # the corner reached, or the safety stop holding the robot next to it (a doorway's jamb beside the
            # corner): on to the next (preempts)
            if to_corner < self.cfg.tracker.corner_radius or (
                    to_corner < self.cfg.tracker.blocked_corner_radius and self.tracker.status == TrackerStatus.BLOCKED):
                self._current = self._path.pop(0)
                self.tracker.set_target(*self._current)
            self.tracker.set_slippery(self.loco.slipping)
            v = self.tracker.step(pose, state.time)
            self.loco.set_command(*v)
        return cmd

    def tick(self) -> None:
        self.robot.write_command(self.control_tick(self.robot.read_state()))
        self.robot.step()

    def run_for(self, seconds: float) -> None:
        for _ in range(max(1, round(seconds / self.robot.dt))):
            self.tick()

    # ---- goals --------------------------------------------------------------------------------
    def go_to(self, x: float, y: float, yaw: float | None = None) -> None:
        self._path = []
        self.tracker.set_target(x, y, yaw)

    def follow(self, path: np.ndarray) -> None:
        """Walk a polyline (odometry frame) corner by corner, so doorways are not cut diagonally."""
        pts = [np.asarray(p, float) for p in np.asarray(path, float)[1:]]  # the first point is the robot
        if not pts:
            return
        self._current = pts.pop(0)
        self._path = pts
        self.tracker.set_target(*self._current)

    def hold(self) -> None:
        self._path = []
        self.tracker.cancel()

    @property
    def arrived(self) -> bool:
        return not self._path and self.tracker.status in (TrackerStatus.ARRIVED, TrackerStatus.IDLE)

    @property
    def fallen(self) -> bool:
        return self.loco.mode == "fallen"
