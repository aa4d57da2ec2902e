"""Depth odometry: back-projection, kiss-icp on rendered frames, degenerate frames, fusion under drift.

These are *perception* unit tests: the robot is placed at scripted poses by writing its free joint
(and the servo joint) and calling ``mj_forward`` before each render -- no physics, no locomotion.
The walking robot is what ``t2e bench odometry`` measures.
"""

from __future__ import annotations

import itertools
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from talk2escape.config import OdometryConfig, RunConfig
from talk2escape.perception.depth_odometry import (
    DepthOdometry,
    between,
    compose,
    pose2d_to_matrix,
)
from talk2escape.perception.pointcloud import (
    CloudParams,
    backproject,
    camera_to_body,
    depth_to_body_cloud,
    remove_self,
    voxel_downsample,
)
from talk2escape.robot.interface import CameraIntrinsics, View
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.payload import SERVO_JOINT

BASE_Z = 0.27


def _sim(preset: str = "none") -> SimGo2:
    return SimGo2(RunConfig().with_overrides({"world.name": "corridor", "faults.preset": preset, "seed": 3}))


@pytest.fixture(scope="module")
def sim():
    s = _sim()
    yield s
    s.close()


def place(sim: SimGo2, x: float, y: float, yaw: float, servo: float = 0.0) -> None:
    """Scripted pose (test fixture): write the free joint and the servo joint, then forward kinematics."""
    m, d = sim.model, sim.data
    d.qpos[0:3] = [x, y, BASE_Z]
    d.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    d.qpos[m.jnt_qposadr[m.joint(SERVO_JOINT).id]] = servo
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)


def frame_at(sim: SimGo2, pose, t: float, servo: float = 0.0):
    place(sim, *pose, servo=servo)
    f = sim.grab_frame()
    f.time = t
    return f


def scripted_path(length: float = 3.0, step: float = 0.1, turn_deg: float = 20.0) -> list[np.ndarray]:
    """Down the corridor from x = 1 m, turning gently left over the last third (10 Hz at <= 1 m/s)."""
    poses, n = [], round(length / step)
    p = np.array([1.0, 0.0, 0.0])
    for i in range(n + 1):
        poses.append(p.copy())
        dyaw = math.radians(turn_deg) / (n / 3) if i >= 2 * n / 3 else 0.0
        p = compose(p, np.array([step, 0.0, dyaw]))
    return poses


def drifting_leg(poses: list[np.ndarray], scale: float, yaw_bias: float, dt: float) -> list[np.ndarray]:
    """Leg odometry that integrates the true increments with a scale error and a yaw-rate bias."""
    leg = [poses[0].copy()]
    for a, b in itertools.pairwise(poses):
        d = between(a, b)
        leg.append(compose(leg[-1], np.array([scale * d[0], scale * d[1], d[2] + yaw_bias * dt])))
    return leg


# ---- point clouds ---------------------------------------------------------------------------------
def test_backprojection_pixel_math_and_invalid_pixels():
    K = CameraIntrinsics(8, 6, fx=4.0, fy=4.0, cx=4.0, cy=3.0)
    depth = np.full((6, 8), 2.0, np.float32)
    depth[0, 0] = 0.0
    depth[1, 1] = np.nan
    depth[2, 2] = 50.0  # beyond max_range
    pts = backproject(depth, K, max_range=10.0)
    assert len(pts) == 48 - 3
    assert np.allclose(pts[:, 2], 2.0)
    # pixel (u=6, v=5): x = (6 - 4) * 2 / 4 = 1, y = (5 - 3) * 2 / 4 = 1
    assert np.any(np.all(np.isclose(pts, [1.0, 1.0, 2.0]), axis=1))
    assert len(backproject(depth, K, stride=2, max_range=10.0)) == 12 - 2  # (0,0) and (2,2) fall on the stride


def test_camera_to_body_uses_the_servo_angle_and_self_box():
    ahead = np.array([[0.0, 0.0, 1.0]])  # 1 m along the optical axis
    front = camera_to_body(ahead, 0.0)[0]
    left = camera_to_body(ahead, math.pi / 2)[0]
    assert front[0] == pytest.approx(1.0 + 0.005, abs=1e-6) and abs(front[1]) < 1e-9
    assert left[1] == pytest.approx(1.0 + 0.025, abs=1e-6) and left[0] == pytest.approx(-0.02, abs=1e-6)
    pts = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, -0.3], [1.5, 0.0, 0.0]])
    assert np.allclose(remove_self(pts), [[1.5, 0.0, 0.0]])
    grid = np.random.default_rng(0).uniform(0, 1, (2000, 3))
    down = voxel_downsample(grid, 0.25)
    assert len(down) == 64 and np.all(down > 0) and np.all(down < 1)


def test_rendered_end_wall_lies_where_it_is_in_the_body_frame(sim):
    # facing the corridor's closed east end (inner face x = 12.05 m) from x = 9 m: 3.05 m ahead
    f = frame_at(sim, (9.0, 0.0, 0.0), 0.0)
    pts = depth_to_body_cloud(f.depth, f.intrinsics, f.servo_angle, CloudParams(max_range=8.0, stride=1))
    wall = pts[(np.abs(pts[:, 1]) < 0.4) & (pts[:, 2] > 0.0)]
    assert len(wall) > 500
    assert np.median(wall[:, 0]) == pytest.approx(3.05, abs=0.01)
    assert np.percentile(np.abs(wall[:, 0] - 3.05), 95) < 0.02
    # body turned to face -y, camera servo turned +90 deg: the same wall is now 1.55 m to the *left*
    f = frame_at(sim, (10.5, 0.0, -math.pi / 2), 0.0, servo=math.pi / 2)
    assert f.servo_angle == pytest.approx(math.pi / 2, abs=1e-6)
    pts = depth_to_body_cloud(f.depth, f.intrinsics, f.servo_angle, CloudParams(max_range=8.0, stride=1))
    wall = pts[(np.abs(pts[:, 0]) < 0.4) & (pts[:, 2] > 0.0)]
    assert np.median(wall[:, 1]) == pytest.approx(1.55, abs=0.01)
    # and none of the robot itself (its trunk is in the lower part of the forward image)
    assert not np.any((np.abs(pts[:, 0]) < 0.3) & (np.abs(pts[:, 1]) < 0.15) & (np.abs(pts[:, 2]) < 0.15))


# ---- kiss-icp on rendered frames --------------------------------------------------------------------
def test_kiss_icp_recovers_a_scripted_camera_trajectory(sim):
    """kiss-icp alone (its steps composed, no fusion) against the scripted truth, with a poor leg guess."""
    poses = scripted_path()
    dt = 0.1
    leg = drifting_leg(poses, scale=1.10, yaw_bias=math.radians(1.0), dt=dt)
    odo = DepthOdometry(OdometryConfig())
    icp_traj = None
    for i, (p, l) in enumerate(zip(poses, leg)):
        odo.update_leg(pose2d_to_matrix(l, BASE_Z), i * dt)
        r = odo.update_frame(frame_at(sim, p, i * dt))
        if r.reason == "seed":
            icp_traj = p.copy()
        else:
            assert r.used, r
            icp_traj = compose(icp_traj, r.icp_step)
    dist = sum(np.linalg.norm(b[:2] - a[:2]) for a, b in itertools.pairwise(poses))
    err = np.linalg.norm(icp_traj[:2] - poses[-1][:2])
    assert err / dist < 0.03, (icp_traj, poses[-1])
    assert abs(math.degrees(icp_traj[2] - poses[-1][2])) < 1.5
    assert odo.stats.degenerate_frames == 0 and odo.stats.fused == len(poses) - 1
    assert odo.stats.icp_ms_p50() > 0


def test_degenerate_frames_fall_back_to_leg_odometry_and_are_counted(sim):
    odo = DepthOdometry(OdometryConfig())
    still = np.array([3.0, 0.0, 0.0])
    t = 0.0
    odo.update_leg(pose2d_to_matrix(still, BASE_Z), t)
    assert odo.update_frame(frame_at(sim, still, t)).reason == "seed"
    # 1. empty depth (no returns at all)
    t += 0.1
    f = frame_at(sim, still, t)
    f.depth = np.zeros_like(f.depth)
    r = odo.update_frame(f)
    assert (r.used, r.reason, r.points) == (False, "too_few_points", 0)
    # 2. a frame the driver dropped
    t += 0.1
    f = frame_at(sim, still, t)
    f.dropped = True
    assert odo.update_frame(f).reason == "dropped"
    # 3. a jump no robot could make: 0.6 m in 0.1 s (6 m/s; say it was picked up and carried). The
    #    legs report it too, so kiss-icp's initial guess is there and ICP confirms the step -- which is
    #    still rejected, being beyond max_speed
    t += 0.1
    leg = still + np.array([0.6, 0.0, 0.0])
    odo.update_leg(pose2d_to_matrix(leg, BASE_Z), t)
    r = odo.update_frame(frame_at(sim, (3.6, 0.0, 0.0), t))
    assert r.reason == "jump" and not r.used
    assert r.icp_step is not None and r.icp_step[0] == pytest.approx(0.6, abs=0.05)  # ICP did see the step
    assert odo.stats.degenerate == {"dropped": 1, "too_few_points": 1, "jump": 1, "inconsistent": 0}
    assert odo.stats.degenerate_frames == 3 and odo.stats.map_resets == 1
    # the estimate followed the legs through all three
    assert np.allclose(odo.pose2d, leg, atol=1e-6)
    # and ICP comes back: a fresh map is seeded, the next step is fused again
    for k in range(2):
        t += 0.1
        leg = leg + np.array([0.05, 0.0, 0.0])
        odo.update_leg(pose2d_to_matrix(leg, BASE_Z), t)
        r = odo.update_frame(frame_at(sim, (3.6 + 0.05 * (k + 1), 0.0, 0.0), t))
        assert r.reason == ("seed" if k == 0 else None)
    assert r.used and odo.stats.fused == 1


def test_four_views_register_as_one_denser_frame(sim):
    odo = DepthOdometry(OdometryConfig())
    p = np.array([7.5, 0.3, 0.0])
    odo.update_leg(pose2d_to_matrix(p, BASE_Z), 0.0)
    odo.update_frame(frame_at(sim, p, 0.0))
    forward_points = len(odo.cloud_from_frame(frame_at(sim, p, 0.0)))
    views = []
    for k, heading in enumerate((0, 90, 180, 270)):
        f = frame_at(sim, p, 0.5 + 0.5 * k, servo=math.radians(heading))
        views.append(View(heading_deg=heading, frame=f, pose_odom=np.eye(4), base_pose_odom=pose2d_to_matrix(p, BASE_Z)))
    odo.update_leg(pose2d_to_matrix(p, BASE_Z), 2.0)
    r = odo.update_views(views)
    assert r.used and r.points > 2 * forward_points
    assert np.linalg.norm(r.icp_step[:2]) < 0.03 and abs(r.icp_step[2]) < math.radians(1.0)
    assert odo.stats.frames == 2


# ---- fusion -----------------------------------------------------------------------------------------
def test_under_drift_the_fused_estimate_beats_leg_only():
    """Synthetic drifting leg odometry (5 % scale, 0.5 deg/s yaw bias) fused with ICP on field-noisy depth."""
    sim = _sim("field")  # depth noise, holes and dropped frames (no physics here, so no latency)
    try:
        poses = scripted_path(length=3.0, turn_deg=30.0)
        dt = 0.1
        leg = drifting_leg(poses, scale=1.05, yaw_bias=math.radians(0.5), dt=dt)
        odo = DepthOdometry(OdometryConfig())
        for i, (p, l) in enumerate(zip(poses, leg)):
            odo.update_leg(pose2d_to_matrix(l, BASE_Z), i * dt)
            odo.update_frame(frame_at(sim, p, i * dt))
        truth, fused, legp = poses[-1], odo.pose2d, leg[-1]
        err = lambda e: (np.linalg.norm(e[:2] - truth[:2]), abs(math.degrees(math.remainder(e[2] - truth[2], math.tau))))
        (ep_f, ey_f), (ep_l, ey_l) = err(fused), err(legp)
        assert ep_l > 0.1 and ey_l > 1.0  # the injected drift is real
        assert ep_f < 0.3 * ep_l and ey_f < 0.3 * ey_l, (fused, legp, truth)
        assert odo.stats.fused >= len(poses) - 1 - odo.stats.degenerate_frames - 1
        assert odo.leg_scale == pytest.approx(1 / 1.05, abs=0.02)  # it learnt that the legs over-report distance
    finally:
        sim.close()


def test_perception_never_imports_the_simulator():
    code = ("import sys, talk2escape.perception.depth_odometry, talk2escape.perception.pointcloud; "
            "bad = [m for m in sys.modules if m.startswith('talk2escape.sim') or m == 'talk2escape.sim.robot' "
            "or m.startswith('talk2escape.control')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_propose_then_commit_is_kiss_icps_register_frame(sim):
    """The split registration gives kiss-icp's own poses and map, frame for frame."""
    from kiss_icp.kiss_icp import KissICP

    from talk2escape.perception.depth_odometry import gated_kiss_icp_class

    odo = DepthOdometry(OdometryConfig())
    clouds = [odo.cloud_from_frame(frame_at(sim, p, 0.1 * i)) for i, p in enumerate(scripted_path(1.0))]
    ref = KissICP(odo._new_icp().config)
    gated = gated_kiss_icp_class()(ref.config)
    for cloud in clouds:
        ref.register_frame(cloud, np.zeros(len(cloud)))
        gated.commit(gated.propose(cloud))
        assert np.array_equal(ref.last_pose, gated.last_pose)
    assert np.array_equal(ref.local_map.point_cloud(), gated.local_map.point_cloud())


def test_a_rejected_registration_leaves_the_map_alone(sim):
    """With reset_after_rejections > 1, a jump is rejected without rebuilding the map: the next good
    frame is fused against the map seeded before it (no new seed, map-anchored position kept)."""
    odo = DepthOdometry(OdometryConfig(reset_after_rejections=3))
    pose, t = np.array([3.0, 0.0, 0.0]), 0.0
    odo.update_leg(pose2d_to_matrix(pose, BASE_Z), t)
    assert odo.update_frame(frame_at(sim, pose, t)).reason == "seed"
    points_before = len(odo._icp.local_map.point_cloud())
    t += 0.1  # carried 0.6 m in 0.1 s: a jump, rejected
    jumped = pose + np.array([0.6, 0.0, 0.0])
    odo.update_leg(pose2d_to_matrix(jumped, BASE_Z), t)
    assert odo.update_frame(frame_at(sim, jumped, t)).reason == "jump"
    assert odo.stats.map_resets == 0 and len(odo._icp.local_map.point_cloud()) == points_before
    t += 0.5  # the next frame, a plausible step from the last registered one, is fused against the old map
    ahead = jumped + np.array([0.05, 0.0, 0.0])
    odo.update_leg(pose2d_to_matrix(ahead, BASE_Z), t)
    r = odo.update_frame(frame_at(sim, ahead, t))
    assert r.used and r.reason is None and odo.stats.seeds == 1
    assert r.icp_step[0] == pytest.approx(0.65, abs=0.05)
    assert np.allclose(odo.pose2d[:2], ahead[:2], atol=0.05)
    # three rejections in a row do rebuild it
    for k in range(3):
        t += 0.1
        far = ahead + np.array([0.6 * (k + 1), 0.0, 0.0])
        odo.update_leg(pose2d_to_matrix(far, BASE_Z), t)
        assert odo.update_frame(frame_at(sim, far, t)).reason == "jump"
    assert odo.stats.map_resets == 1 and odo._icp is None
