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
    # the payload servo while a plan swept it (/lowlevel/servo): K samples, empty when it was not swept
    servo_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) s, the servo state's stamp
    servo_angle: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) rad, measured

    def __post_init__(self):
        n, m = len(self.t), len(self.cmd_t)
        for name in ("q", "dq", "tau_est", "imu_quat", "imu_gyro", "imu_accel", "foot_force", "tick",
                     "base_pos", "base_vel"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"RobotLog.{name}: {len(getattr(self, name))} rows, the log has {n} states")
        for name in ("cmd_q", "cmd_dq", "cmd_kp", "cmd_kd", "cmd_tau"):
            if len(getattr(self, name)) != m:
                raise ValueError(f"RobotLog.{name}: {len(getattr(self, name))} rows, the log has {m} commands")
        if len(self.servo_angle) != len(self.servo_t):
            raise ValueError(f"RobotLog.servo_angle: {len(self.servo_angle)} rows, the log has {len(self.servo_t)} "
                             "servo samples")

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


class LogError(ValueError):
    """A run folder or log file holds no usable low-level log; the message names the file."""


def robot_log_from_topics(topics: dict[str, dict[str, np.ndarray]], meta: dict | None = None,
                          source: str = "log") -> RobotLog:
    """A :class:`RobotLog` from the low-level topics (``mission/lowlevel_log.py``'s batches, merged)."""
    from talk2escape.mission.lowlevel_log import TOPIC_CMD, TOPIC_ESTIMATE, TOPIC_SERVO, TOPIC_STATE

    for topic in (TOPIC_STATE, TOPIC_CMD):
        if topic not in topics or not len(topics[topic]["t"]):
            raise LogError(f"{source}: no {topic} messages (a run recorded before low-level logging, or one that "
                           "never reached the robot)")
    s, c = topics[TOPIC_STATE], topics[TOPIC_CMD]
    # one row per tick: a state logged twice (a repeat while the robot had no news) is kept once
    keep = np.r_[True, np.diff(s["t"]) > 0]
    s = {k: v[keep] for k, v in s.items()}
    n = len(s["t"])
    if TOPIC_ESTIMATE in topics and len(topics[TOPIC_ESTIMATE]["t"]):
        e = topics[TOPIC_ESTIMATE]
        idx = np.clip(np.searchsorted(e["t"], s["t"], side="right") - 1, 0, len(e["t"]) - 1)
        pos, vel = e["pos"][idx], e["vel"][idx]
    else:
        pos, vel = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    servo_t, servo_angle = np.zeros(0), np.zeros(0)
    if TOPIC_SERVO in topics and len(topics[TOPIC_SERVO]["t"]):  # one sample per servo state (read more than once)
        servo_t, first = np.unique(topics[TOPIC_SERVO]["t"], return_index=True)
        servo_angle = topics[TOPIC_SERVO]["angle"][first]
    return RobotLog(t=s["t"], q=s["q"], dq=s["dq"], tau_est=s["tau_est"], imu_quat=s["imu_quat"],
                    imu_gyro=s["imu_gyro"], imu_accel=s["imu_accel"], foot_force=s["foot_force"],
                    tick=s["tick"].astype(np.int64), cmd_t=c["t"], cmd_q=c["q"], cmd_dq=c["dq"], cmd_kp=c["kp"],
                    cmd_kd=c["kd"], cmd_tau=c["tau"], base_pos=pos, base_vel=vel, meta=dict(meta or {}),
                    servo_t=servo_t, servo_angle=servo_angle)


def read_robot_log(path) -> RobotLog:
    """The low-level log of a run folder (its ``log.mcap``), a ``log.mcap`` itself or a ``.npz`` of a RobotLog.
    The run's ``lowlevel_meta.json`` (plan, segments) becomes ``meta``."""
    import json
    from pathlib import Path

    from talk2escape.mission.lowlevel_log import read_lowlevel

    path = Path(path)
    folder = path if path.is_dir() else path.parent
    mcap = path / "log.mcap" if path.is_dir() else path
    if not mcap.exists():
        raise LogError(f"{mcap}: no such log (give a run folder of t2e deploy or t2e sysid collect)")
    meta = {}
    meta_path = folder / "lowlevel_meta.json"
    if meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text())
        except ValueError:
            raise LogError(f"{meta_path}: not valid JSON") from None
    if mcap.suffix == ".npz":
        log = RobotLog.load_npz(mcap)
        log.meta = meta
        return log
    try:
        topics = read_lowlevel(mcap)
    except Exception as exc:  # the mcap reader raises its own types for a truncated or foreign file
        raise LogError(f"{mcap}: cannot read the MCAP log ({type(exc).__name__}: {exc})") from None
    return robot_log_from_topics(topics, meta, str(mcap))
