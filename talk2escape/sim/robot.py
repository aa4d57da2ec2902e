"""The MuJoCo implementation of the robot interface.

This is the only code that reads or writes MjData for the robot. It behaves like the Unitree
low-level loop: every physics step it applies the last LowCmd through the motor torque law, and
the servo follows its goal at the servo's profile velocity (a real servo's speed limit), with the
torque limit enforced by the position actuator's force range.
"""

from __future__ import annotations

import math
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Callable

import mujoco
import numpy as np
from numba import njit

from talk2escape.config import RunConfig
from talk2escape.robot import go2
from talk2escape.robot.interface import CameraFrame, CameraIntrinsics, DepthFrame, LowCmd, LowState, ServoState
from talk2escape.sim.faults import FaultInjector, resolve_faults
from talk2escape.sim.payload import CAMERA_NAME, SERVO_ACTUATOR, SERVO_JOINT, SERVO_RANGE, camera_intrinsics_px
from talk2escape.sim.scene import Scene, build_scene
from talk2escape.sim.worlds import Pose2D, World
from talk2escape.sim.worlds.reality_world import WorldEffects, WorldReality

CONTROL_PERIOD = 0.002  # s: the Go2's low-level loop runs at 500 Hz
CONTACT_THRESHOLD = 8.0  # N of normal force before a foot counts as in contact


@njit(cache=True)
def motor_torques(q, dq, kp, kd, tau, qpos, qvel, qadr, vadr, act, limits, ctrl):
    """The motor drivers' torque law (``interface.lowcmd_torque``) into the actuators' ``ctrl``, every
    physics step."""
    for j in range(12):
        t = tau[j] + kp[j] * (q[j] - qpos[qadr[j]]) + kd[j] * (dq[j] - qvel[vadr[j]])
        ctrl[act[j]] = min(max(t, -limits[j]), limits[j])


@njit(cache=True)
def motor_torques_lagged(q, dq, kp, kd, tau, qpos, qvel, qadr, vadr, act, limits, alpha, board, applied, ctrl):
    """:func:`motor_torques` with a first-order lag of the motor torque (``robot.actuator_lag_s``): ``board`` gets
    the motor board's torque law (clipped), ``applied`` (and ``ctrl``) follows it by ``alpha`` per physics step."""
    for j in range(12):
        t = tau[j] + kp[j] * (q[j] - qpos[qadr[j]]) + kd[j] * (dq[j] - qvel[vadr[j]])
        board[j] = min(max(t, -limits[j]), limits[j])
        applied[j] += alpha * (board[j] - applied[j])
        ctrl[act[j]] = applied[j]


@dataclass
class GroundTruth:
    """MuJoCo's truth about the base: for metrics, benchmarks and the oracle only."""

    pos: np.ndarray  # (3,) world
    quat: np.ndarray  # (4,) w x y z, world <- base
    lin_vel_world: np.ndarray  # (3,)
    ang_vel_body: np.ndarray  # (3,)
    lin_vel_body: np.ndarray  # (3,)
    rpy: np.ndarray  # (3,) roll, pitch, yaw
    time: float

    @property
    def yaw(self) -> float:
        return float(self.rpy[2])

    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, self.quat)
        T[:3, :3] = R.reshape(3, 3)
        T[:3, 3] = self.pos
        return T


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of a w x y z quaternion (the same conversion the LowState encoder uses)."""
    from talk2escape.robot.unitree_wire import quat_to_rpy as rpy

    return np.array(rpy(q))


StepHook = Callable[["SimGo2"], None]


class SimGo2:
    """A Go2 with the servo camera in a MuJoCo world, behind the :class:`~talk2escape.robot.interface.Robot` ports."""

    def __init__(self, cfg: RunConfig | None = None, world: World | None = None, start: Pose2D | None = None,
                 scene: Scene | None = None, world_reality: WorldReality | None = None):
        self.cfg = cfg or RunConfig()
        self.scene = scene or build_scene(self.cfg, world, start, world_reality)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = CONTROL_PERIOD
        self._substeps = max(1, round(CONTROL_PERIOD / m.opt.timestep))
        # joint addresses in Unitree motor order (names carry the mapping; see robot/go2.py)
        jids = [m.joint(n).id for n in go2.JOINT_NAMES]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jids])
        self._act = np.array([m.actuator(n).id for n in go2.MOTOR_NAMES])
        self._servo_act = m.actuator(SERVO_ACTUATOR).id
        sj = m.joint(SERVO_JOINT).id
        self._servo_qadr, self._servo_vadr = m.jnt_qposadr[sj], m.jnt_dofadr[sj]
        self._sensor = {m.sensor(i).name: (m.sensor_adr[i], m.sensor_dim[i]) for i in range(m.nsensor)}
        # the 500 Hz reads, as index arrays / slices into sensordata (looked up once)
        self._touch_adr = np.array([self._sensor[f"{leg}_touch"][0] for leg in go2.UNITREE_LEGS])
        self._imu_slices = tuple(slice(int(self._sensor[n][0]), int(self._sensor[n][0] + self._sensor[n][1]))
                                 for n in ("imu_quat", "imu_gyro", "imu_accel"))
        self._base = m.body("base").id
        self._cmd = LowCmd()
        self._servo_goal = 0.0
        self._servo_setpoint = 0.0
        self._tick = 0
        self._renderer = None
        self.pre_step_hooks: list[StepHook] = []  # perturbations and test probes (sim only)
        self.fault_params = resolve_faults(self.cfg.faults, self.cfg.seed)
        self.faults = FaultInjector(self.fault_params, m, [m.geom(leg).id for leg in go2.UNITREE_LEGS], self._base) \
            if self.fault_params.any else None
        # qpos history for camera latency: a frame shows the world as it was `latency` ago
        self._latency_ticks = round(self.fault_params.camera_latency_s / CONTROL_PERIOD)
        self._qpos_history: deque[np.ndarray] = deque(maxlen=self._latency_ticks + 1)
        # the robot against the nominal one (robot.*; motor strength and payload are in the model itself)
        rc = self.cfg.robot
        # command latency: a LowCmd takes effect this many ticks after it arrives (a delay line of commands)
        self.command_delay_ticks = round(rc.command_latency_s / CONTROL_PERIOD)
        self._cmd_line: deque[LowCmd] = deque(maxlen=self.command_delay_ticks + 1)
        # actuator lag: the applied torque follows the motor board's by a first-order lag per physics step
        self._lag_alpha = -math.expm1(-m.opt.timestep / rc.actuator_lag_s) if rc.actuator_lag_s > 0 else 0.0
        self._tau_board = np.zeros(12)  # the motor boards' torque (what tau_est reports) when lagged
        self._tau_applied = np.zeros(12)
        self._lag_primed = False
        bias = np.asarray(rc.imu_gyro_bias_rad_s, float)
        self._gyro_bias = bias if np.any(bias) else None
        # a reality's world keys: persons driven before every physics step, mirrors in every depth image
        live = self.scene.live
        self.world_effects = WorldEffects(live, m, self.cfg.camera.depth_min, self.cfg.camera.depth_max) \
            if live is not None and live.active else None
        self.reset()

    # ---- lifecycle ----------------------------------------------------------------------------
    def reset(self, keyframe: str | None = None) -> None:
        key = keyframe or ("stand" if self.cfg.robot.start == "standing" else "lie")
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(key).id)
        mujoco.mj_forward(self.model, self.data)
        q = self.data.qpos[self._qadr].copy()
        self._cmd = LowCmd.hold(q) if key == "stand" else LowCmd.hold(q, kp=5.0, kd=0.5)
        self._servo_goal = self._servo_setpoint = float(self.data.qpos[self._servo_qadr])
        self.data.ctrl[self._servo_act] = self._servo_setpoint
        self._tick = 0
        self._qpos_history.clear()
        self._cmd_line.clear()  # until the first command's delay is over, the robot holds the one it started with
        self._cmd_line.extend([self._cmd] * self.command_delay_ticks)
        self._lag_primed = False
        self._tau_board[:] = 0.0
        if self.world_effects is not None:
            self.world_effects.reset()

    @property
    def time(self) -> float:
        return float(self.data.time)

    # ---- robot interface ----------------------------------------------------------------------
    def read_state(self) -> LowState:
        d = self.data
        sd = d.sensordata
        forces = sd[self._touch_adr]
        sq, sg, sa = self._imu_slices
        quat, gyro = sd[sq].copy(), sd[sg].copy()
        dq = d.qvel[self._vadr]
        if self._gyro_bias is not None:
            gyro += self._gyro_bias  # robot.imu_gyro_bias_rad_s: the IMU's own offset
        if self.faults is not None:
            quat, gyro = self.faults.corrupt_imu(quat, gyro)
            dq = self.faults.corrupt_joint_velocity(dq)
        return LowState(
            q=d.qpos[self._qadr],  # (index arrays: these are copies already)
            dq=dq,
            # the torque the motor boards command (unscaled by motor strength, ahead of the actuator lag)
            tau_est=self._tau_board.copy() if self._lag_alpha else d.actuator_force[self._act],
            imu_quat=quat,
            imu_gyro=gyro,
            imu_accel=sd[sa].copy(),
            foot_force=forces,
            foot_contact=forces > CONTACT_THRESHOLD,
            tick=self._tick,
            time=float(d.time),
        )

    def write_command(self, cmd: LowCmd) -> None:
        fixed = {}
        for name in ("q", "dq", "kp", "kd", "tau"):
            value = getattr(cmd, name)
            if type(value) is np.ndarray and value.shape == (12,) and value.dtype == np.float64:
                continue
            if np.shape(value) != (12,):
                raise ValueError(f"LowCmd.{name}: expected 12 values in Unitree order, got shape {np.shape(getattr(cmd, name))}")
            fixed[name] = np.asarray(value, float)  # the motor kernel takes float64 arrays
        self._cmd = replace(cmd, **fixed) if fixed else cmd

    def step(self) -> None:
        """Advance one 500 Hz control tick (one or more physics steps)."""
        m, d = self.model, self.data
        servo_step = self.cfg.servo.max_speed * m.opt.timestep
        cmd = self._cmd
        if self.command_delay_ticks:
            # robot.command_latency_s: this tick applies the command that was the newest `delay` ticks ago
            self._cmd_line.append(cmd)
            cmd = self._cmd_line[0]
        for _ in range(self._substeps):
            if self.faults is not None:
                self.faults.pre_step(m, d)
            if self.world_effects is not None:
                self.world_effects.pre_step(m, d)
            for hook in self.pre_step_hooks:
                hook(self)
            # the motor drivers see the true encoder velocity; only the reported one is corrupted
            if self._lag_alpha:
                if not self._lag_primed:  # the lag starts settled on the first torque (no start-up transient)
                    motor_torques(cmd.q, cmd.dq, cmd.kp, cmd.kd, cmd.tau, d.qpos, d.qvel, self._qadr, self._vadr,
                                   np.arange(12), go2.TORQUE_LIMITS, self._tau_applied)
                    self._lag_primed = True
                motor_torques_lagged(cmd.q, cmd.dq, cmd.kp, cmd.kd, cmd.tau, d.qpos, d.qvel, self._qadr, self._vadr,
                                      self._act, go2.TORQUE_LIMITS, self._lag_alpha, self._tau_board,
                                      self._tau_applied, d.ctrl)
            else:
                motor_torques(cmd.q, cmd.dq, cmd.kp, cmd.kd, cmd.tau, d.qpos, d.qvel, self._qadr, self._vadr,
                               self._act, go2.TORQUE_LIMITS, d.ctrl)
            # profile velocity: the setpoint travels toward the goal no faster than max_speed
            err = self._servo_goal - self._servo_setpoint
            self._servo_setpoint += min(max(err, -servo_step), servo_step)
            d.ctrl[self._servo_act] = self._servo_setpoint
            mujoco.mj_step(m, d)
        self._tick += 1
        if self._latency_ticks:
            self._qpos_history.append(d.qpos.copy())

    def command_servo(self, angle: float) -> None:
        lo, hi = SERVO_RANGE
        if not lo <= angle <= hi:
            raise ValueError(f"servo angle {angle:.3f} rad outside the servo range [{lo:.3f}, {hi:.3f}]")
        self._servo_goal = float(angle)

    def read_servo(self) -> ServoState:
        d = self.data
        return ServoState(
            angle=float(self._read("servo_pos")[0]),
            velocity=float(self._read("servo_vel")[0]),
            target=self._servo_goal,
            torque=float(d.actuator_force[self._servo_act]),
        )

    @contextmanager
    def _past_pose(self):
        """Render inside this with camera latency: the world as it was ``latency`` ago."""
        m, d = self.model, self.data
        if not (self._latency_ticks and self._qpos_history):
            yield
            return
        now = d.qpos.copy()
        d.qpos[:] = self._qpos_history[0]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        try:
            yield
        finally:
            d.qpos[:] = now
            mujoco.mj_kinematics(m, d)
            mujoco.mj_camlight(m, d)

    def grab_frame(self) -> CameraFrame:
        """The newest camera frame. With latency it shows the world as it was ``latency`` ago; a
        dropped frame comes back with ``dropped=True`` and no depth (as a USB hiccup would)."""
        r = self.renderer
        with self._past_pose():
            rgb, depth, seg = r.render(self.data)
            pose_world = r.camera_pose_world(self.data)
        fx, fy, cx, cy = camera_intrinsics_px(self.cfg.camera)
        if self.world_effects is not None:  # the world's mirrors, before the sensor's own faults
            depth = self.world_effects.depth(depth, pose_world, fx, fy, cx, cy)
        dropped = False
        if self.faults is not None:
            dropped = self.faults.drop_frame()
            depth = np.zeros_like(depth) if dropped else self.faults.corrupt_depth(depth)
        return CameraFrame(
            dropped=dropped,
            rgb=rgb,
            depth=depth,
            segmentation=seg,
            labels=r.labels.names,
            intrinsics=CameraIntrinsics(self.cfg.camera.width, self.cfg.camera.height, fx, fy, cx, cy),
            servo_angle=float(self._read("servo_pos")[0]),
            time=self.time,
            pose_world=pose_world,
        )

    def grab_depth(self) -> DepthFrame:
        """The newest depth-stream frame at ``camera.depth_size`` (one flat render pass, depth read back
        only), with the same latency, drops, noise and holes as :meth:`grab_frame`."""
        r = self.renderer
        w, h = self.cfg.camera.depth_size
        with self._past_pose():
            depth = r.render_depth(self.data, w, h)
            pose_world = r.camera_pose_world(self.data)
        cam = self.cfg.camera.model_copy(update={"width": w, "height": h})
        fx, fy, cx, cy = camera_intrinsics_px(cam)
        if self.world_effects is not None:
            depth = self.world_effects.depth(depth, pose_world, fx, fy, cx, cy)
        dropped = False
        if self.faults is not None:
            dropped = self.faults.drop_frame()
            depth = np.zeros_like(depth) if dropped else self.faults.corrupt_depth(depth)
        return DepthFrame(depth=depth, intrinsics=CameraIntrinsics(w, h, fx, fy, cx, cy),
                          servo_angle=float(self._read("servo_pos")[0]), time=self.time,
                          pose_world=pose_world, dropped=dropped)

    # ---- simulation-only ----------------------------------------------------------------------
    @property
    def renderer(self):
        if self._renderer is None:
            from talk2escape.sim.camera import RgbdRenderer

            self._renderer = RgbdRenderer(self.model, CAMERA_NAME, self.cfg.camera)
        return self._renderer

    def ground_truth(self) -> GroundTruth:
        d = self.data
        pos = d.qpos[0:3].copy()
        quat = d.qpos[3:7].copy()
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        R = R.reshape(3, 3)
        v_world = d.qvel[0:3].copy()
        w_body = d.qvel[3:6].copy()  # free joint angular velocity is in the body frame
        return GroundTruth(pos=pos, quat=quat, lin_vel_world=v_world, ang_vel_body=w_body,
                           lin_vel_body=R.T @ v_world, rpy=quat_to_rpy(quat), time=float(d.time))

    def apply_perturbation(self, force_world: np.ndarray, body: str = "base") -> None:
        """External force on a body for the next steps (benchmarked pushes only; reported as such)."""
        self.data.xfrc_applied[self.model.body(body).id, :3] = force_world

    def _read(self, name: str) -> np.ndarray:
        adr, dim = self._sensor[name]
        return self.data.sensordata[adr:adr + dim]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
