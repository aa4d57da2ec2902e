"""A robot run's low-level log as arrays: what identification and validation read.

A ``t2e deploy`` or ``t2e sysid collect`` run writes every LowCmd as sent and every LowState as received
into its MCAP (one clock: seconds on the deploy process's monotonic clock since the run started);
:func:`read_robot_log` turns those topics back into a :class:`RobotLog`. Nothing here knows the robot's
true parameters: a log holds only what the deploy side saw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RobotLog:
    """Arrays in Unitree motor order (FR, FL, RR, RL; hip, thigh, calf)."""

    # rt/lowstate as received: N samples
    t: np.ndarray  # (N,) s, receive time
    q: np.ndarray  # (N, 12) rad
    dq: np.ndarray  # (N, 12) rad/s
    tau_est: np.ndarray  # (N, 12) N m, the motor boards' torque estimate
    imu_quat: np.ndarray  # (N, 4) w, x, y, z
    imu_gyro: np.ndarray  # (N, 3) rad/s
    imu_accel: np.ndarray  # (N, 3) m/s^2
    foot_force: np.ndarray  # (N, 4) N
    tick: np.ndarray  # (N,) the robot's ms counter
    # rt/lowcmd as sent: M samples
    cmd_t: np.ndarray  # (M,) s, send time
    cmd_q: np.ndarray  # (M, 12)
    cmd_dq: np.ndarray  # (M, 12)
    cmd_kp: np.ndarray  # (M, 12)
    cmd_kd: np.ndarray  # (M, 12)
    cmd_tau: np.ndarray  # (M, 12)
    # the deploy side's state estimate at each LowState (world frame of the estimator)
    base_pos: np.ndarray  # (N, 3) m
    base_vel: np.ndarray  # (N, 3) m/s
    meta: dict = field(default_factory=dict)  # plan name, segments, config

    def __post_init__(self):
        n, m = len(self.t), len(self.cmd_t)
        for name in ("q", "dq", "tau_est", "imu_quat", "imu_gyro", "imu_accel", "foot_force", "tick",
                     "base_pos", "base_vel"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"RobotLog.{name}: {len(getattr(self, name))} rows, the log has {n} states")
        for name in ("cmd_q", "cmd_dq", "cmd_kp", "cmd_kd", "cmd_tau"):
            if len(getattr(self, name)) != m:
                raise ValueError(f"RobotLog.{name}: {len(getattr(self, name))} rows, the log has {m} commands")

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def save_npz(self, path) -> None:
        arrays = {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}
        np.savez_compressed(path, **arrays)

    @classmethod
    def load_npz(cls, path) -> "RobotLog":
        with np.load(path) as z:
            return cls(**{k: z[k] for k in z.files})
