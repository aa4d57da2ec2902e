"""Each injected fault does what it claims, and ground truth stays clean."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from talk2escape.config import RunConfig
from talk2escape.sim.robot import SimGo2, quat_to_rpy
from talk2escape.sim.faults import PRESETS, corrupt_depth, resolve_faults


def test_presets_resolve_and_explicit_fields_win():
    cfg = RunConfig().with_overrides({"faults.preset": "field", "faults.depth_noise_coeff": 0.01})
    p = resolve_faults(cfg.faults, run_seed=3)
    assert p.seed == 3 and p.depth_noise_coeff == 0.01
    assert p.leg_odom_scale_error == PRESETS["field"]["leg_odom_scale_error"]
    assert not resolve_faults(RunConfig().faults).any


def test_gyro_bias_makes_reported_yaw_drift_while_truth_does_not():
    cfg = RunConfig().with_overrides({"faults.gyro_bias_init_dps": 0.5, "faults.seed": 1})
    robot = SimGo2(cfg)
    errors = []
    for _ in range(3):
        for _ in range(500):  # 1 s standing
            robot.step()
        reported = quat_to_rpy(robot.read_state().imu_quat)[2]
        errors.append(abs(math.remainder(reported - robot.ground_truth().yaw, math.tau)))
    assert errors[0] < errors[1] < errors[2]
    expected = abs(robot.faults.yaw_bias) * robot.time
    assert errors[2] == pytest.approx(expected, rel=0.05)
    assert abs(robot.ground_truth().yaw) < 0.01


def test_leg_odometry_scale_error_scales_reported_joint_velocity():
    cfg = RunConfig().with_overrides({"faults.leg_odom_scale_error": 0.05})
    robot = SimGo2(cfg)
    robot.data.qvel[6:18] = 1.0
    assert robot.read_state().dq == pytest.approx(np.full(12, 1.05))


def test_slip_patch_has_lower_friction_where_it_lies():
    cfg = RunConfig().with_overrides({"world.name": "empty", "faults.slip_patches": 1, "faults.seed": 0})
    robot = SimGo2(cfg)
    m, d = robot.model, robot.data
    patch = m.geom("floor/slip_patch/0").id
    floor = m.geom("floor").id
    # settle the standing robot on the patch by placing it there (a test fixture, not locomotion)
    for x_y, expect in [(m.geom_pos[patch][:2], 0.25), ((12.0, 12.0), 0.8)]:
        robot.reset()
        d.qpos[0:2] = x_y
        mujoco.mj_forward(m, d)
        for _ in range(200):
            robot.step()
        feet = {m.geom(leg).id for leg in ("FR", "FL", "RR", "RL")}
        mus = [d.contact[i].friction[0] for i in range(d.ncon) if {d.contact[i].geom1, d.contact[i].geom2} & feet]
        assert len(mus) >= 4 and all(mu == pytest.approx(expect) for mu in mus)
        ground = {d.contact[i].geom1 for i in range(d.ncon)} | {d.contact[i].geom2 for i in range(d.ncon)}
        assert floor in ground and patch not in ground  # the patch is a film on the floor


def test_depth_noise_has_the_configured_magnitude_and_holes_read_zero():
    rng = np.random.default_rng(0)
    depth = np.full((240, 320), 2.0, np.float32)
    noisy = corrupt_depth(depth, noise_coeff=0.005, hole_fraction=0.0, rng=rng)
    assert np.std(noisy - depth) == pytest.approx(0.005 * 4.0, rel=0.05)  # sigma = c z^2 = 2 cm at 2 m
    far = corrupt_depth(np.full((240, 320), 4.0, np.float32), 0.005, 0.0, rng)
    assert np.std(far - 4.0) == pytest.approx(0.08, rel=0.05)  # grows with range
    holed = corrupt_depth(depth, 0.0, 0.03, rng)
    assert 0.03 <= np.mean(holed == 0) < 0.06


def test_camera_latency_shows_the_past():
    cfg = RunConfig().with_overrides({"faults.camera_latency_s": 0.05})
    robot = SimGo2(cfg)
    robot.command_servo(math.pi / 2)
    for _ in range(60):
        robot.step()
    frame = robot.grab_frame()
    now_yaw = robot.read_servo().angle
    R = frame.pose_world[:3, :3]
    z_axis = R[:, 2]  # optical axis in the world
    shown = math.atan2(z_axis[1], z_axis[0])
    # the servo moves at 5.5 rad/s, so 50 ms ago it was ~0.27 rad behind
    assert now_yaw - shown == pytest.approx(0.05 * cfg.servo.max_speed, abs=0.05)
    robot.close()
