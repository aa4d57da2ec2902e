"""Base state estimation from what the Go2 hardware also has: IMU, joint encoders, foot contacts.

* Orientation and angular velocity come straight from the IMU (quaternion, gyro).
* Position and linear velocity come from a linear Kalman filter in the style of the MIT Cheetah 3
  estimator (Bledt et al., 2018): state ``[p, v, p_foot x 4]`` in the world (odometry) frame, the IMU
  acceleration drives the prediction, and leg kinematics (Pinocchio) supply the measurements: foot
  position relative to the base, zero foot velocity for stance feet and, for stance feet, the height
  of the ground (flat-ground assumption, ``z = foot radius``). Swing feet get a huge process noise
  and are effectively ignored.
* :class:`GroundTruthEstimator` is for debugging only: it returns whatever the caller fed it with
  :meth:`GroundTruthEstimator.feed` (in simulation, ``SimGo2.ground_truth()``). This package never
  imports the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from talk2escape.control.kinematics import GRAVITY, LegState, _quat_wxyz_to_mat
from talk2escape.robot import go2
from talk2escape.robot.interface import LowState


@dataclass
class BaseEstimate:
    """The base's state as the controllers see it (world = odometry frame, z up)."""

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


def rpy_from_R(R: np.ndarray) -> np.ndarray:
    roll = np.arctan2(R[2, 1], R[2, 2])
    pitch = -np.arcsin(np.clip(R[2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


class KalmanEstimator:
    """Linear Kalman filter over leg kinematics and IMU acceleration (18 states, up to 28 measurements)."""

    name = "kalman"

    def __init__(self, dt: float = 0.002, accel_noise: float = 0.5, foot_process_noise: float = 0.002,
                 swing_noise: float = 1e3, foot_pos_noise: float = 0.002, foot_vel_noise: float = 0.05,
                 foot_height_noise: float = 0.005, imu_pos=(-0.02557, 0.0, 0.04232)):
        self.dt = dt
        self.accel_noise = accel_noise
        self.foot_process_noise = foot_process_noise
        self.swing_noise = swing_noise
        self.foot_pos_noise = foot_pos_noise
        self.foot_vel_noise = foot_vel_noise
        self.foot_height_noise = foot_height_noise
        self.imu_pos = np.asarray(imu_pos, float)
        n = 18
        A = np.eye(n)
        A[0:3, 3:6] = dt * np.eye(3)
        self.A = A
        self.Bu = np.zeros((n, 3))
        self.Bu[0:3] = 0.5 * dt * dt * np.eye(3)
        self.Bu[3:6] = dt * np.eye(3)
        # measurements: 12 relative foot positions (p_f - p), 12 foot velocities (-v), 4 foot heights
        H = np.zeros((28, n))
        for i in range(4):
            H[3 * i:3 * i + 3, 0:3] = -np.eye(3)
            H[3 * i:3 * i + 3, 6 + 3 * i:9 + 3 * i] = np.eye(3)
            H[12 + 3 * i:15 + 3 * i, 3:6] = -np.eye(3)  # measured: R (J dq + w x r) = -v for a still foot
            H[24 + i, 8 + 3 * i] = 1.0
        self.H = H
        self.x = np.zeros(n)
        self.P = np.eye(n) * 0.01
        self.initialized = False
        self.ground_z = go2.FOOT_RADIUS
        self.estimate: BaseEstimate | None = None

    def reset(self, pos=(0.0, 0.0, go2.STAND_BASE_HEIGHT)) -> None:
        self.x[:] = 0.0
        self.x[0:3] = pos
        self.P = np.eye(18) * 0.01
        self.initialized = False

    def update(self, state: LowState, legs: LegState, contact: np.ndarray | None = None) -> BaseEstimate:
        """One filter step; ``contact`` (4,) bool overrides the measured foot contacts (e.g. AND-ed with the plan)."""
        R = _quat_wxyz_to_mat(state.imu_quat)
        w = np.asarray(state.imu_gyro, float)
        contact = np.asarray(state.foot_contact if contact is None else contact, bool)
        feet_world_rel = legs.foot_pos @ R.T  # (4, 3) R r_i
        if not self.initialized:
            # start over the feet: height from the lowest feet, horizontal position kept
            z = self.ground_z - float(np.min(feet_world_rel[:, 2]))
            self.x[2] = z
            self.x[3:6] = 0.0
            for i in range(4):
                self.x[6 + 3 * i:9 + 3 * i] = self.x[0:3] + feet_world_rel[i]
            self.initialized = True
        # ---- predict with the IMU specific force (rotated to the world, gravity added back) ------------
        acc = R @ np.asarray(state.imu_accel, float) + np.array([0.0, 0.0, -GRAVITY])
        # the IMU is off the base origin: remove the centripetal term w x (w x r_imu) (small)
        acc -= R @ np.cross(w, np.cross(w, self.imu_pos))
        x = self.A @ self.x + self.Bu @ acc
        dt = self.dt
        q_diag = np.empty(18)
        q_diag[0:3] = (0.5 * dt * dt * self.accel_noise) ** 2 + 1e-8
        q_diag[3:6] = (dt * self.accel_noise) ** 2
        fq = np.where(contact, self.foot_process_noise, self.swing_noise) ** 2 * dt
        q_diag[6:] = np.repeat(fq, 3)
        P = self.A @ self.P @ self.A.T
        P[np.diag_indices(18)] += q_diag
        # ---- measurements ------------------------------------------------------------------------------
        vel_rel = (legs.foot_vel + np.cross(w, legs.foot_pos)) @ R.T  # R (J dq + w x r)
        y = np.concatenate([feet_world_rel.ravel(), vel_rel.ravel(), np.full(4, self.ground_z)])
        big = self.swing_noise
        r_pos = np.repeat(np.where(contact, self.foot_pos_noise, big), 3) ** 2
        r_vel = np.repeat(np.where(contact, self.foot_vel_noise, big), 3) ** 2
        r_h = np.where(contact, self.foot_height_noise, big) ** 2
        Rm = np.concatenate([r_pos, r_vel, r_h])
        H = self.H
        PHt = P @ H.T
        S = H @ PHt
        S[np.diag_indices(28)] += Rm
        innov = y - H @ x
        # K = P H^T S^-1 via one Cholesky solve of the symmetric S
        L = np.linalg.cholesky(S)
        Kt = np.linalg.solve(L.T, np.linalg.solve(L, PHt.T))  # (28, 18) = S^-1 H P
        x = x + Kt.T @ innov
        P = P - PHt @ Kt
        self.x = x
        self.P = 0.5 * (P + P.T)
        self.estimate = BaseEstimate(pos=x[0:3].copy(), vel=x[3:6].copy(), R=R, omega_body=w.copy(), rpy=rpy_from_R(R))
        return self.estimate


class GroundTruthEstimator:
    """Debugging only: returns the state the caller fed from the simulator's ground truth.

    Call :meth:`feed` with an object that has ``pos``, ``quat`` (w x y z), ``lin_vel_world`` and
    ``ang_vel_body`` (``SimGo2.ground_truth()`` has them) before each controller update.
    """

    name = "ground_truth"

    def __init__(self):
        self._truth = None
        self.estimate: BaseEstimate | None = None

    def feed(self, truth) -> None:
        self._truth = truth

    def reset(self, pos=None) -> None:
        self._truth = None

    def update(self, state: LowState, legs: LegState, contact: np.ndarray | None = None) -> BaseEstimate:
        t = self._truth
        if t is None:
            raise RuntimeError("GroundTruthEstimator: feed(sim.ground_truth()) before every update")
        R = _quat_wxyz_to_mat(t.quat)
        self.estimate = BaseEstimate(pos=np.array(t.pos, float), vel=np.array(t.lin_vel_world, float), R=R,
                                     omega_body=np.array(t.ang_vel_body, float), rpy=rpy_from_R(R))
        return self.estimate


def make_estimator(name: str, dt: float = 0.002, **kwargs):
    if name == "kalman":
        return KalmanEstimator(dt=dt, **kwargs)
    if name == "ground_truth":
        return GroundTruthEstimator()
    raise ValueError(f"locomotion.estimator: unknown estimator {name!r} (kalman | ground_truth)")
