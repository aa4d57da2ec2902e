"""The servo-camera payload on the Go2's back: a yaw servo carrying a RealSense-D435-like camera.

Geometry comes from :mod:`talk2escape.robot.go2` (shared with the hardware kinematics), so the
camera pose the perception layer computes from the measured servo angle matches the model.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from talk2escape.config import CameraConfig, ServoConfig
from talk2escape.robot import go2
from talk2escape.sim.go2_model import ROBOT_GEOM_GROUP

CAMERA_NAME = "rgbd"
SERVO_JOINT = "servo_yaw"
SERVO_ACTUATOR = "servo"
# Extended-position mode: the sweep goes 0 -> 90 -> 180 -> 270 deg without wrapping.
SERVO_RANGE = (-0.35, 1.5 * math.pi + 0.35)
HORN_BODY_MASS = 0.012  # the horn and bracket; most of the payload mass is servo + camera


def camera_intrinsics_px(cfg: CameraConfig) -> tuple[float, float, float, float]:
    """Pinhole (fx, fy, cx, cy) in pixels for the configured resolution and fields of view.

    OpenCV convention: pixel (col, row) has its centre at integer coordinates, so the principal point
    of a centred optical axis is ((W - 1) / 2, (H - 1) / 2).
    """
    fx = 0.5 * cfg.width / math.tan(math.radians(cfg.hfov_deg) / 2)
    fy = 0.5 * cfg.height / math.tan(math.radians(cfg.vfov_deg) / 2)
    return fx, fy, 0.5 * (cfg.width - 1), 0.5 * (cfg.height - 1)


def payload_mass(servo: ServoConfig, camera: CameraConfig) -> float:
    return servo.mass + HORN_BODY_MASS + camera.mass


def add_servo_camera(spec: mujoco.MjSpec, servo: ServoConfig, camera: CameraConfig) -> None:
    """Add the payload to the robot's ``base`` body in ``spec`` (motors and sensors included)."""
    base = spec.body("base")
    mount = go2.SERVO_MOUNT_POS
    h = go2.SERVO_AXIS_HEIGHT
    servo_body = base.add_body(name="servo_body", pos=list(mount))
    servo_body.mass = servo.mass
    servo_body.ipos = [0, 0, h / 2]
    servo_body.inertia = [servo.mass * (0.048**2 + h**2) / 12, servo.mass * (0.034**2 + h**2) / 12,
                          servo.mass * (0.034**2 + 0.048**2) / 12]
    servo_body.explicitinertial = True
    servo_body.add_geom(name="servo_case", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.017, 0.024, h / 2],
                        pos=[0, 0, h / 2], rgba=[0.1, 0.1, 0.1, 1], group=ROBOT_GEOM_GROUP,
                        contype=0, conaffinity=0)

    horn = servo_body.add_body(name="camera_horn", pos=[0, 0, h])
    horn.add_joint(name=SERVO_JOINT, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                   range=list(SERVO_RANGE), damping=0.01, armature=0.002, frictionloss=0.005)
    m = HORN_BODY_MASS + camera.mass
    cam_pos = go2.CAMERA_ON_HORN
    horn.mass = m
    horn.ipos = list(cam_pos * camera.mass / m)
    horn.inertia = [camera.mass * (0.09**2 + 0.025**2) / 12 + 1e-6, camera.mass * (0.025**2 + 0.025**2) / 12 + 1e-6,
                    camera.mass * (0.09**2 + 0.025**2) / 12 + 1e-6]
    horn.explicitinertial = True
    horn.add_geom(name="camera_bracket", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.01, cam_pos[2] / 2],
                  pos=[0, 0, cam_pos[2] / 2], rgba=[0.3, 0.3, 0.3, 1], group=ROBOT_GEOM_GROUP,
                  contype=0, conaffinity=0)
    horn.add_geom(name="camera_case", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.0125, 0.045, 0.0125],
                  pos=list(cam_pos - np.array([0.0125, 0, 0])), rgba=[0.15, 0.15, 0.17, 1],
                  group=ROBOT_GEOM_GROUP, contype=0, conaffinity=0)
    # MuJoCo cameras look along -z with +y up: looking along horn +x with up +z.
    fx, fy, _, _ = camera_intrinsics_px(camera)
    pixel = 3e-6  # nominal pixel pitch; only the ratios matter to the renderer
    horn.add_camera(
        name=CAMERA_NAME,
        pos=list(cam_pos),
        quat=_xyaxes_to_quat([0, -1, 0], [0, 0, 1]),
        resolution=[camera.width, camera.height],
        sensor_size=[camera.width * pixel, camera.height * pixel],
        focal_pixel=[fx, fy],
    )
    act = spec.add_actuator(name=SERVO_ACTUATOR, target=SERVO_JOINT, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=servo.kp, dampratio=servo.damping_ratio)
    act.ctrlrange = list(SERVO_RANGE)
    act.ctrllimited = True
    act.forcerange = [-servo.max_torque, servo.max_torque]
    act.forcelimited = True
    spec.add_sensor(name="servo_pos", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                    objname=SERVO_JOINT)
    spec.add_sensor(name="servo_vel", type=mujoco.mjtSensor.mjSENS_JOINTVEL, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                    objname=SERVO_JOINT)


def _xyaxes_to_quat(x: list[float], y: list[float]) -> list[float]:
    xa, ya = np.array(x, float), np.array(y, float)
    R = np.column_stack([xa, ya, np.cross(xa, ya)])
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.flatten())
    return list(q)
