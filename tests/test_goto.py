"""The tracker in closed loop: the Go2 walks under MPC in MuJoCo; success is judged in ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from talk2escape.sim.worlds.base import OpenRoom
from talk2escape.config import RunConfig
from talk2escape.navigation.stack import RobotStack
from talk2escape.sim.robot import SimGo2


def _fallen(robot) -> bool:
    gt = robot.ground_truth()
    return gt.pos[2] < 0.15 or max(abs(gt.rpy[0]), abs(gt.rpy[1])) > 0.8


@pytest.fixture()
def stack():
    cfg = RunConfig().with_overrides({"world.name": "open_room", "navigation.depth_odometry": False})
    robot = SimGo2(cfg, world=OpenRoom())
    s = RobotStack(robot, cfg)
    s.run_for(0.5)
    yield s
    robot.close()


def test_reaches_a_target_3m_away_within_15s(stack):
    robot = stack.robot
    start = robot.ground_truth().pos[:2].copy()
    # the odometry frame starts at the robot, aligned with it (yaw 0 in this room)
    target_odom = stack.pose2d[:2] + np.array([2.4, 1.8])  # 3.0 m away
    target_world = start + np.array([2.4, 1.8])
    stack.go_to(*target_odom)
    t0 = robot.time
    while robot.time - t0 < 15.0 and not stack.arrived:
        stack.tick()
        assert not _fallen(robot)
    assert stack.arrived, f"not there after 15 s: status {stack.tracker.status}"
    stack.run_for(0.5)
    assert np.linalg.norm(robot.ground_truth().pos[:2] - target_world) < 0.25


def test_preemption_turns_the_robot_toward_the_new_target(stack):
    robot = stack.robot
    stack.go_to(*(stack.pose2d[:2] + np.array([3.0, 0.0])))
    stack.run_for(2.5)
    gt = robot.ground_truth()
    assert gt.pos[0] > 0.3 and abs(gt.yaw) < 0.4  # walking along +x
    new_target = gt.pos[:2] + np.array([0.0, 2.5])  # now to its left
    stack.go_to(*(stack.pose2d[:2] + np.array([0.0, 2.5])))
    yaw0 = gt.yaw
    stack.run_for(2.5)
    gt2 = robot.ground_truth()
    bearing = math.atan2(new_target[1] - gt2.pos[1], new_target[0] - gt2.pos[0])
    assert gt2.yaw > yaw0 + 0.6  # turned counter-clockwise
    assert abs(math.remainder(gt2.yaw - bearing, math.tau)) < 0.6  # facing the new target
    assert gt2.pos[1] > gt.pos[1] + 0.2 and not _fallen(robot)
