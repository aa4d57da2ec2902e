"""Foundation: model facts, motor order, the LowCmd law, the servo camera and the export."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pytest

from talk2escape.config import ConfigError, RunConfig
from talk2escape.robot import go2
from talk2escape.robot.capture import capture_views
from talk2escape.robot.interface import LowCmd, Robot, lowcmd_torque
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.payload import payload_mass
from talk2escape.sim.scene import build_scene
from talk2escape.sim.worlds.base import Pose2D, add_box, add_floor, add_lights


# ---- model facts ---------------------------------------------------------------------------------
def test_mass_joint_ranges_and_torque_limits():
    cfg = RunConfig()
    m = build_scene(cfg).model
    base = m.body("base").id
    expected = 15.206 + payload_mass(cfg.servo, cfg.camera)
    assert m.body_subtreemass[base] == pytest.approx(expected, rel=0.01)
    assert go2.ROBOT_MASS == pytest.approx(15.206, abs=1e-3)
    for leg in go2.UNITREE_LEGS:
        assert tuple(m.joint(f"{leg}_hip_joint").range) == pytest.approx((-1.0472, 1.0472))
        thigh = (-1.5708, 3.4907) if leg.startswith("F") else (-0.5236, 4.5379)
        assert tuple(m.joint(f"{leg}_thigh_joint").range) == pytest.approx(thigh)
        assert tuple(m.joint(f"{leg}_calf_joint").range) == pytest.approx((-2.7227, -0.83776))
        assert tuple(m.actuator(f"{leg}_hip").ctrlrange) == pytest.approx((-23.7, 23.7))
        assert tuple(m.actuator(f"{leg}_thigh").ctrlrange) == pytest.approx((-23.7, 23.7))
        assert tuple(m.actuator(f"{leg}_calf").ctrlrange) == pytest.approx((-45.43, 45.43))
        assert m.geom(leg).size[0] == pytest.approx(0.022)
        assert m.body(f"{leg}_hip").mass[0] == pytest.approx(0.678)
        assert m.body(f"{leg}_thigh").mass[0] == pytest.approx(1.152)
        assert m.body(f"{leg}_calf").mass[0] == pytest.approx(0.241352)
    assert m.body("FL_hip").pos == pytest.approx([0.1934, 0.0465, 0.0])
    assert m.body("RR_hip").pos == pytest.approx([-0.1934, -0.0465, 0.0])
    assert m.body("FR_thigh").pos == pytest.approx([0.0, -0.0955, 0.0])
    assert m.body("FL_calf").pos == pytest.approx([0.0, 0.0, -0.213])
    # torque-control joint properties, not menagerie's damping of 2
    dof = m.joint("FR_calf_joint").dofadr[0]
    assert 0.1 <= m.dof_damping[dof] <= 0.3 and 0.01 <= m.dof_armature[dof] <= 0.04
    assert m.dof_frictionloss[dof] == pytest.approx(0.2)
    stand = m.key("stand")
    assert stand.qpos[2] == pytest.approx(0.27)
    assert stand.qpos[7:19] == pytest.approx([0, 0.9, -1.8] * 4)
    names = {m.sensor(i).name for i in range(m.nsensor)}
    assert {"imu_quat", "imu_gyro", "imu_accel", "FR_touch", "FL_touch", "RR_touch", "RL_touch"} <= names


def test_motor_order_round_trip_and_known_permutation():
    x = np.arange(12.0)
    assert np.array_equal(go2.to_unitree(go2.to_mujoco(x)), x)
    assert np.array_equal(go2.to_mujoco(go2.to_unitree(x)), x)
    # MuJoCo body order starts with FL, which is Unitree's second leg (motors 3..5)
    assert list(go2.to_mujoco(x)[:6]) == [3, 4, 5, 0, 1, 2]
    assert list(go2.to_mujoco(np.array(["FR", "FL", "RR", "RL"]))) == ["FL", "FR", "RL", "RR"]


def test_sim_state_is_in_unitree_order():
    robot = SimGo2(RunConfig())
    robot.data.qpos[robot.model.joint("FL_calf_joint").qposadr[0]] = -1.234
    mujoco.mj_forward(robot.model, robot.data)
    assert robot.read_state().q[5] == pytest.approx(-1.234)  # FL calf is Unitree motor 5


def test_lowcmd_torque_law_and_clipping():
    cmd = LowCmd(q=np.full(12, 1.0), dq=np.zeros(12), kp=np.full(12, 10.0), kd=np.full(12, 2.0), tau=np.full(12, 0.5))
    q = np.full(12, 0.8)
    dq = np.full(12, 0.25)
    tau = lowcmd_torque(cmd, q, dq)
    assert tau == pytest.approx(np.full(12, 0.5 + 10 * 0.2 - 2 * 0.25))  # 2.0 N m each
    cmd.kp[:] = 500.0  # 0.5 + 100 - 0.5 = 100 N m, beyond every limit
    tau = lowcmd_torque(cmd, q, dq)
    assert tau == pytest.approx(go2.TORQUE_LIMITS)
    cmd.kp[:] = -500.0
    assert lowcmd_torque(cmd, q, dq) == pytest.approx(-go2.TORQUE_LIMITS)


def test_sim_applies_the_lowcmd_law():
    robot = SimGo2(RunConfig())
    st = robot.read_state()
    cmd = LowCmd(q=st.q + 0.1, kp=np.full(12, 20.0), kd=np.zeros(12), tau=np.full(12, 1.0))
    robot.write_command(cmd)
    robot.step()  # the torque of the first physics step uses the state read above
    first = robot.data.ctrl[robot._act]
    assert first == pytest.approx(np.full(12, 1.0 + 20 * 0.1), abs=1e-9)
    with pytest.raises(ValueError, match="LowCmd.kp"):
        robot.write_command(LowCmd(kp=np.zeros(3)))


def test_sim_is_a_robot():
    assert isinstance(SimGo2(RunConfig()), Robot)


# ---- servo camera --------------------------------------------------------------------------------
@dataclass
class MarkerWorld:
    """A red marker 2 m to the robot's left and a wall 3 m in front."""

    name: str = "marker_test"
    spawn: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))

    def add_to(self, spec):
        add_floor(spec)
        add_lights(spec, [(0, 0, 3.0)])
        add_box(spec.worldbody, "marker", pos=(0.0, 2.0, 0.15), half=(0.1, 0.1, 0.1), rgba=(1, 0, 0, 1))
        add_box(spec.worldbody, "wall", pos=(3.05, 0.0, 1.0), half=(0.05, 3.0, 1.0), rgba=(0.8, 0.8, 0.8, 1))


@pytest.fixture(scope="module")
def marker_views():
    cfg = RunConfig()
    robot = SimGo2(cfg, world=MarkerWorld())
    for _ in range(100):
        robot.step()
    views = capture_views(robot, cfg.servo, np.eye(4))
    yield robot, views
    robot.close()


def test_sweep_is_counter_clockwise_and_takes_simulated_time(marker_views):
    robot, views = marker_views
    assert [v.heading_deg for v in views] == [0, 90, 180, 270]
    for v in views:
        assert math.degrees(v.servo_angle) == pytest.approx(v.heading_deg, abs=1.0)
    times = [v.time for v in views]
    # 90 deg at <= 5.5 rad/s takes at least 0.285 s of simulated time between views
    assert all(b - a >= (math.pi / 2) / RunConfig().servo.max_speed for a, b in zip(times, times[1:]))


def test_marker_on_the_left_is_centred_in_the_90_degree_view(marker_views):
    _, views = marker_views
    front, left = views[0], views[1]
    marker = front.frame.labels.index("marker")
    assert not np.any(front.segmentation == marker)
    ys, xs = np.nonzero(left.segmentation == marker)
    assert len(xs) > 50
    w = left.intrinsics.width
    assert abs(xs.mean() - w / 2) < 0.1 * w
    # red in the RGB image where the labels say marker
    rgb = left.rgb[ys, xs].astype(float).mean(axis=0)
    assert rgb[0] > 1.5 * rgb[1] and rgb[0] > 1.5 * rgb[2]


def test_depth_and_back_projection_hit_the_wall(marker_views):
    _, views = marker_views
    v = views[0]
    T = v.pose_world
    K = v.intrinsics
    # the wall's face is the plane x = 3.0; compare depth with the ray-plane distance along the optical axis
    for (row, col) in [(60, 100), (80, 220), (40, 160)]:
        d = float(v.depth[row, col])
        assert d > 0 and v.segmentation[row, col] == v.frame.labels.index("wall")
        ray_cam = np.array([(col - K.cx) / K.fx, (row - K.cy) / K.fy, 1.0])
        ray_w = T[:3, :3] @ ray_cam
        t = (3.0 - T[0, 3]) / ray_w[0]  # ray parameter where it meets x = 3.0 (z_cam = t)
        assert d == pytest.approx(t, rel=0.01)
        p = T[:3, :3] @ (ray_cam * d) + T[:3, 3]
        assert abs(p[0] - 3.0) < 0.02


def test_pose_odom_uses_measured_servo_angle(marker_views):
    robot, views = marker_views
    for v in views:
        assert v.pose_odom == pytest.approx(v.base_pose_odom @ go2.base_T_camera(v.servo_angle))


def test_depth_range_limits():
    cfg = RunConfig().with_overrides({"camera.depth_max": 2.5})
    robot = SimGo2(cfg, world=MarkerWorld())
    frame = robot.grab_frame()
    assert frame.depth.max() <= 2.5 and frame.depth.min() == 0.0  # the 3 m wall reads "no data"
    robot.close()


def test_depth_stream_equals_the_frames_depth_in_its_own_buffer():
    """grab_depth draws into an offscreen buffer of its own size without multisampling; at the colour
    resolution its depth is the frame's depth bit for bit, and at half the width it sees the same wall."""
    robot = SimGo2(RunConfig(), world=MarkerWorld())
    frame, depth = robot.grab_frame(), robot.grab_depth()
    assert depth.depth.shape == frame.depth.shape
    assert np.array_equal(depth.depth, frame.depth) and (frame.depth > 0).mean() > 0.5
    robot.close()
    half = SimGo2(RunConfig().with_overrides({"camera.depth_width": 160}), world=MarkerWorld())
    small = half.grab_depth().depth
    assert small.shape == (120, 160)
    ok = (small > 0) & (frame.depth[::2, ::2] > 0)
    assert ok.mean() > 0.5
    assert np.median(np.abs(small - frame.depth[::2, ::2])[ok]) < 0.01
    half.close()


_RENDER_DIGEST = """
import hashlib, sys
from talk2escape.config import RunConfig
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.worlds import world_for_scene
robot = SimGo2(RunConfig(), world=world_for_scene("t2e/house_s0000"))
frame, depth = robot.grab_frame(), robot.grab_depth()
digest = hashlib.sha256()
for a in (frame.rgb, frame.depth, frame.segmentation, depth.depth):
    digest.update(a.tobytes())
print(digest.hexdigest())
"""


def test_the_rasterisers_thread_count_leaves_every_pixel_as_it_was():
    """A parallel campaign's workers render on one thread (``LP_NUM_THREADS=0``): colour, depth and labels
    are the same bytes as with Mesa's default threads. Mesa reads the variable once, so one process each."""
    import os
    import subprocess
    import sys

    def digest(threads: str | None) -> str:
        env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
        if threads is not None:
            env["LP_NUM_THREADS"] = threads
        out = subprocess.run([sys.executable, "-c", _RENDER_DIGEST], env=env, capture_output=True, text=True,
                             timeout=300, check=True)
        return out.stdout.strip().splitlines()[-1]

    assert digest("0") == digest(None) == digest("2")


# ---- config and export ---------------------------------------------------------------------------
def test_config_round_trip_and_clear_errors(tmp_path):
    cfg = RunConfig().with_overrides({"camera.width": 160, "servo.max_speed": 6.0})
    cfg.save(tmp_path)
    again = RunConfig.load(tmp_path)
    assert again == cfg
    (tmp_path / "bad.yaml").write_text("camera:\n  widht: 10\n")
    with pytest.raises(ConfigError, match="camera.widht"):
        RunConfig.load(tmp_path / "bad.yaml")
    with pytest.raises(ConfigError, match="servo.max_speed"):
        RunConfig().with_overrides({"servo.max_speed": -1})


def test_export_loads_in_plain_mujoco(tmp_path):
    from typer.testing import CliRunner

    from talk2escape.cli.main import app

    result = CliRunner().invoke(app, ["sim", "export", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    motors = [m.actuator(i).name for i in range(m.nu)]
    assert [n for n in motors if n != "servo"] == list(go2.MOTOR_NAMES)
    assert "servo" in motors and m.joint("servo_yaw").type == mujoco.mjtJoint.mjJNT_HINGE
    assert m.camera("rgbd").id >= 0
    assert (tmp_path / "config.yaml").exists()


def test_every_subcommand_has_help():
    import typer
    from typer.testing import CliRunner

    from talk2escape.cli.main import app

    runner = CliRunner()
    root = typer.main.get_command(app)
    checked = 0

    def walk(cmd, path):
        nonlocal checked
        res = runner.invoke(app, [*path, "--help"])
        assert res.exit_code == 0, f"{' '.join(path)}: {res.output}"
        checked += 1
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                walk(sub, [*path, name])

    walk(root, [])
    assert checked >= 6  # root, three groups, and their commands
