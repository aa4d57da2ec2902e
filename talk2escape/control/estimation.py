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

import math

import numpy as np

from talk2escape.control.kernels import kalman_step
from talk2escape.control.kinematics import GRAVITY, LegState, _quat_wxyz_to_mat
from talk2escape.robot import go2
from talk2escape.robot.interface import BaseEstimate, LowState


def rpy_from_R(R: np.ndarray) -> np.ndarray:
    r20 = float(R[2, 0])
    roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
    pitch = -math.asin(min(1.0, max(-1.0, r20)))
    yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    return np.array([roll, pitch, yaw])


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors or row-stacks (..., 3) (np.cross is slow on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


class KalmanEstimator:
    """Linear Kalman filter over leg kinematics and IMU acceleration.

    The 18-state filter ``[p, v, p_foot x 4]`` is block-diagonal by axis once the orientation is taken
    from the IMU (every model and measurement matrix acts on x, y and z separately), so it runs as
    three exactly equivalent 6-state filters ``[p_a, v_a, p_foot1_a .. p_foot4_a]``, batched.
    Measurements per axis: 4 relative foot positions, 4 stance-foot velocities, 4 stance-foot heights
    (z only; the x/y rows get an infinite variance). Once the gain has converged for the current
    contact pattern (change below ``freeze_tol``) it is reused until the pattern changes
    (``freeze_tol=0``: recompute every tick).
    """

    name = "kalman"
    _INF = 1e6

    def __init__(self, dt: float = 0.002, accel_noise: float = 0.5, foot_process_noise: float = 0.002,
                 swing_noise: float = 1e3, foot_pos_noise: float = 0.002, foot_vel_noise: float = 0.05,
                 foot_height_noise: float = 0.005, ground_z: float = go2.FOOT_RADIUS, freeze_tol: float = 1e-4,
                 imu_pos=(-0.02557, 0.0, 0.04232), slip_gate: float = 0.25, slip_noise: float = 1.0):
        self.dt = dt
        self.accel_noise = accel_noise
        self.foot_process_noise = foot_process_noise
        self.swing_noise = swing_noise
        self.foot_pos_noise = foot_pos_noise
        self.foot_vel_noise = foot_vel_noise
        self.foot_height_noise = foot_height_noise
        self.slip_gate = float(slip_gate)
        self.imu_pos = np.asarray(imu_pos, float)
        A = np.eye(6)
        A[0, 1] = dt
        self.A = A
        self.b = np.array([0.5 * dt * dt, dt, 0.0, 0.0, 0.0, 0.0])
        H = np.zeros((12, 6))
        for i in range(4):
            H[i, 0], H[i, 2 + i] = -1.0, 1.0  # p_f - p
            H[4 + i, 1] = -1.0  # a still stance foot: R (J dq + w x r) = -v
            H[8 + i, 2 + i] = 1.0  # stance foot height = ground
        self.H = H
        self.Ht = H.T.copy()
        self.x = np.zeros((3, 6))  # per axis
        self.P = np.tile(np.eye(6) * 0.01, (2, 1, 1))  # [x and y, z]
        self.initialized = False
        self.ground_z = ground_z
        self.estimate: BaseEstimate | None = None
        self.vel_prior = np.zeros(3)
        self._imu_pos_f = tuple(float(v) for v in self.imu_pos)
        self._y = np.zeros((3, 12))
        self._y[:, 8:12] = ground_z
        self.freeze_tol = freeze_tol
        # [contact/slip code, ticks with it, gain frozen, covariance steps] (see kernels.kalman_step)
        self._status = np.array([-1, 0, 0, 0], np.int64)
        self._Kt = np.zeros((2, 12, 6))  # the gain S^-1 H P of each covariance block
        # process and measurement noise for each of the 256 (contact, slipping) patterns: bits 0-3 say
        # which feet are in contact, bits 4-7 which of those slip. A slipping stance foot is no longer a
        # fixed point: its zero-velocity measurement gets slip_noise and the foot may move (swing noise
        # on its position state), so the base velocity follows the IMU and the other feet instead.
        self.slip_noise = float(slip_noise)
        self._q_tab = np.zeros((256, 6))
        self._r_tab = np.zeros((256, 2, 12))
        big = self._INF
        for code in range(256):
            c = np.array([(code >> i) & 1 for i in range(4)], bool)
            slip = np.array([(code >> (4 + i)) & 1 for i in range(4)], bool) & c
            fixed = c & ~slip
            self._q_tab[code, 0] = (0.5 * dt * dt * accel_noise) ** 2 + 1e-8
            self._q_tab[code, 1] = (dt * accel_noise) ** 2
            self._q_tab[code, 2:] = np.where(fixed, foot_process_noise, swing_noise) ** 2 * dt
            self._r_tab[code, :, 0:4] = np.where(c, foot_pos_noise ** 2, big)
            self._r_tab[code, :, 4:8] = np.where(fixed, foot_vel_noise ** 2, np.where(c, slip_noise ** 2, big))
            self._r_tab[code, 0, 8:12] = big
            self._r_tab[code, 1, 8:12] = np.where(c, foot_height_noise ** 2, big)
        self.slipping = np.zeros(4, bool)  # stance feet whose velocity measurement was down-weighted this tick
        self.foot_vel_world = np.zeros((4, 3))  # foot velocities, world, with the IMU-propagated base velocity

    def reset(self, pos=(0.0, 0.0, go2.STAND_BASE_HEIGHT)) -> None:
        self.x[:] = 0.0
        self.x[:, 0] = pos
        self.P = np.tile(np.eye(6) * 0.01, (2, 1, 1))
        self.initialized = False
        self._status[:3] = (-1, 0, 0)

    @property
    def pos(self) -> np.ndarray:
        return self.x[:, 0].copy()

    @property
    def vel(self) -> np.ndarray:
        return self.x[:, 1].copy()

    def update(self, state: LowState, legs: LegState, contact: np.ndarray | None = None) -> BaseEstimate:
        """One filter step; ``contact`` (4,) bool overrides the measured foot contacts (e.g. AND-ed with the plan)."""
        contact = np.asarray(state.foot_contact if contact is None else contact, bool)
        R, feet_rel, pos, vel, rpy = np.empty((3, 3)), np.empty((4, 3)), np.empty(3), np.empty(3), np.empty(3)
        self.vel_prior, self.foot_vel_world = np.empty(3), np.empty((4, 3))
        if self.slip_gate > 0.0:
            self.slipping = np.zeros(4, bool)
        else:
            self.slipping = np.array(self.slipping, bool)
        gyro = np.array(state.imu_gyro, float)
        # the predict / measure / gain / update arithmetic is one compiled call (control/kernels.py)
        kalman_step(np.asarray(state.imu_quat, float), gyro, np.asarray(state.imu_accel, float), contact,
                    legs.foot_pos, legs.foot_vel, self.imu_pos, GRAVITY, self.ground_z, self.slip_gate,
                    not self.initialized, self.A, self.b, self.H, self._q_tab, self._r_tab, self.x, self.P, self._Kt,
                    self._y, self.slipping, R, feet_rel, self.vel_prior, self.foot_vel_world, self._status,
                    self.freeze_tol, pos, vel, rpy)
        self.initialized = True
        self.feet_rel = feet_rel  # the controller reuses it this tick
        self.estimate = BaseEstimate(pos=pos, vel=vel, R=R, omega_body=gyro, rpy=rpy)
        return self.estimate


class GroundTruthEstimator:
    """Debugging only: returns the state the caller fed from the simulator's ground truth.

    Call :meth:`feed` with an object that has ``pos``, ``quat`` (w x y z), ``lin_vel_world`` and
    ``ang_vel_body`` (``SimGo2.ground_truth()`` has them) before each controller update.
    """

    name = "ground_truth"

    def __init__(self, slip_gate: float = 0.25):
        self._truth = None
        self.estimate: BaseEstimate | None = None
        self.slip_gate = float(slip_gate)
        self.vel_prior = np.zeros(3)
        self.foot_vel_world = np.zeros((4, 3))
        self.slipping = np.zeros(4, bool)

    def feed(self, truth) -> None:
        self._truth = truth

    def reset(self, pos=None) -> None:
        self._truth = None

    def update(self, state: LowState, legs: LegState, contact: np.ndarray | None = None) -> BaseEstimate:
        t = self._truth
        if t is None:
            raise RuntimeError("GroundTruthEstimator: feed(sim.ground_truth()) before every update")
        R = _quat_wxyz_to_mat(t.quat)
        self.vel_prior = np.array(t.lin_vel_world, float)
        w = np.array(t.ang_vel_body, float)
        self.foot_vel_world = (legs.foot_vel + cross3(w, legs.foot_pos)) @ R.T + self.vel_prior
        fv = self.foot_vel_world
        contact = np.asarray(state.foot_contact if contact is None else contact, bool)
        self.slipping = contact & (fv[:, 0] ** 2 + fv[:, 1] ** 2 > self.slip_gate ** 2)
        self.feet_rel = legs.foot_pos @ R.T
        self.estimate = BaseEstimate(pos=np.array(t.pos, float), vel=np.array(t.lin_vel_world, float), R=R,
                                     omega_body=np.array(t.ang_vel_body, float), rpy=rpy_from_R(R))
        return self.estimate


def make_estimator(name: str, dt: float = 0.002, **kwargs):
    if name == "kalman":
        return KalmanEstimator(dt=dt, **kwargs)
    if name == "ground_truth":
        return GroundTruthEstimator(**{k: v for k, v in kwargs.items() if k == "slip_gate"})
    raise ValueError(f"locomotion.estimator: unknown estimator {name!r} (kalman | ground_truth)")
