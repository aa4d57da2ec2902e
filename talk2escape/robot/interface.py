"""The one robot interface that the simulator and the real Unitree Go2 both implement.

Everything is in Unitree motor order (FR, FL, RR, RL; hip, thigh, calf per leg) and SI units.
Upper layers (estimation, control, perception, navigation) only ever see these types.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from talk2escape.robot import go2


@dataclass
class BaseEstimate:
    """The base's state as the controllers see it (world = odometry frame, z up): an estimator's output or the sport mode's report."""

    pos: np.ndarray  # (3,) base origin, world
    vel: np.ndarray  # (3,) base linear velocity, world
    R: np.ndarray  # (3, 3) world <- base
    omega_body: np.ndarray  # (3,) angular velocity, base frame
    rpy: np.ndarray  # (3,) roll, pitch, yaw

    @property
    def omega_world(self) -> np.ndarray:
        return self.R @ self.omega_body

    @property
    def vel_body(self) -> np.ndarray:
        return self.R.T @ self.vel


@dataclass
class LowState:
    """What the robot's low-level loop reads every tick (Unitree ``LowState_`` semantics)."""

    q: np.ndarray  # (12,) joint positions, rad
    dq: np.ndarray  # (12,) joint velocities, rad/s
    tau_est: np.ndarray  # (12,) estimated joint torques, N m
    imu_quat: np.ndarray  # (4,) w, x, y, z: base orientation (world <- IMU)
    imu_gyro: np.ndarray  # (3,) rad/s, IMU frame
    imu_accel: np.ndarray  # (3,) m/s^2, IMU frame, specific force (reads +g at rest)
    foot_force: np.ndarray  # (4,) N, normal contact force per foot (FR, FL, RR, RL)
    foot_contact: np.ndarray  # (4,) bool
    tick: int
    time: float  # s since start (simulated time in sim)


@dataclass
class LowCmd:
    """Per-motor command with Unitree ``LowCmd_`` semantics.

    applied torque = tau + kp * (q - q_meas) + kd * (dq - dq_meas), clipped to the motor limit.
    """

    q: np.ndarray = field(default_factory=lambda: np.zeros(12))
    dq: np.ndarray = field(default_factory=lambda: np.zeros(12))
    kp: np.ndarray = field(default_factory=lambda: np.zeros(12))
    kd: np.ndarray = field(default_factory=lambda: np.zeros(12))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(12))

    @classmethod
    def hold(cls, q: np.ndarray, kp: float = 40.0, kd: float = 1.0) -> "LowCmd":
        """A joint-space PD hold at ``q`` (the usual way to stand before a controller takes over)."""
        return cls(q=np.asarray(q, float).copy(), kp=np.full(12, kp), kd=np.full(12, kd))


_NEG_TORQUE_LIMITS = -go2.TORQUE_LIMITS


def lowcmd_torque(cmd: LowCmd, q_meas: np.ndarray, dq_meas: np.ndarray) -> np.ndarray:
    """The motor driver's torque law, clipped to each motor's limit (Unitree order)."""
    tau = cmd.tau + cmd.kp * (cmd.q - q_meas) + cmd.kd * (cmd.dq - dq_meas)
    return np.minimum(np.maximum(tau, _NEG_TORQUE_LIMITS), go2.TORQUE_LIMITS)  # np.clip, at half its cost


@dataclass
class ServoState:
    angle: float  # rad, measured, relative to the body heading (CCW positive)
    velocity: float  # rad/s
    target: float  # rad, last commanded goal
    torque: float  # N m
    stamp: float | None = None  # s on the robot's clock when it was read (None: now, as in simulation)


@dataclass
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass
class CameraFrame:
    """One RGB-D(-S) image from the servo camera at its current angle.

    Optical frame convention (OpenCV): x right, y down, z forward. ``pose_world`` is the
    world <- camera transform and exists only in simulation (ground truth, for metrics and tests);
    on hardware it is ``None``.
    """

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres along the optical axis, 0 = no return
    segmentation: np.ndarray  # (H, W) int32 label ids (see ``labels``)
    labels: tuple[str, ...]  # id -> label name; 0 is background
    intrinsics: CameraIntrinsics
    servo_angle: float  # measured, rad
    time: float
    pose_world: np.ndarray | None  # (4, 4) or None
    dropped: bool = False  # the driver lost this frame: depth is all zeros, do not use it


@dataclass
class DepthFrame:
    """A depth-only frame from the camera's depth stream (what odometry and obstacle checks read).

    Its resolution is the depth stream's, which may differ from the colour frames' (a D435 streams
    them apart); ``intrinsics`` are the depth stream's. Same conventions as :class:`CameraFrame`."""

    depth: np.ndarray  # (H, W) float32 metres along the optical axis, 0 = no return
    intrinsics: CameraIntrinsics
    servo_angle: float  # measured, rad
    time: float
    pose_world: np.ndarray | None  # (4, 4) or None (hardware)
    dropped: bool = False


def grab_depth(robot) -> "CameraFrame | DepthFrame":
    """The robot's depth-only frame where it has one (``robot.grab_depth()``), else a full frame."""
    grab = getattr(robot, "grab_depth", None)
    return grab() if grab is not None else robot.grab_frame()


@dataclass
class View:
    """A frame from a sweep, tagged with its nominal heading and its pose in the odometry frame."""

    heading_deg: int  # 0, 90, 180, 270 (front, left, back, right)
    frame: CameraFrame
    pose_odom: np.ndarray  # (4, 4) odom <- camera, from the pose estimate and the measured servo angle
    base_pose_odom: np.ndarray  # (4, 4) odom <- base at capture time

    # convenience pass-throughs
    @property
    def rgb(self) -> np.ndarray:
        return self.frame.rgb

    @property
    def depth(self) -> np.ndarray:
        return self.frame.depth

    @property
    def segmentation(self) -> np.ndarray:
        return self.frame.segmentation

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self.frame.intrinsics

    @property
    def pose_world(self) -> np.ndarray | None:
        return self.frame.pose_world

    @property
    def time(self) -> float:
        return self.frame.time

    @property
    def servo_angle(self) -> float:
        return self.frame.servo_angle


@runtime_checkable
class Robot(Protocol):
    """One protocol for the MuJoCo Go2 and the Unitree Go2 over DDS.

    The control loop is: ``state = read_state()``, compute, ``write_command(cmd)``, ``step()``.
    In simulation ``step`` advances physics by ``dt``; on hardware it waits for the next tick.
    """

    dt: float  # control period, s

    def read_state(self) -> LowState: ...

    def write_command(self, cmd: LowCmd) -> None: ...

    def step(self) -> None: ...

    def command_servo(self, angle: float) -> None: ...

    def read_servo(self) -> ServoState: ...

    def grab_frame(self) -> CameraFrame: ...

    # Optional: ``grab_depth() -> DepthFrame``, the depth stream alone at its own resolution (cheaper
    # than a full frame; the simulator renders one flat pass). Robots without it are read through
    # :func:`grab_depth`, which falls back to ``grab_frame``.

    @property
    def time(self) -> float: ...
