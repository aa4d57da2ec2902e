"""The compiled 500 Hz kernels (control/kernels.py) against references written out in numpy / Pinocchio."""

import math

import numpy as np
import pytest

from talk2escape.control import kernels
from talk2escape.control.estimation import KalmanEstimator
from talk2escape.control.kinematics import GRAVITY, LegKinematics, LegState
from talk2escape.robot import go2
from talk2escape.robot.interface import LowState


@pytest.fixture(scope="module")
def kin():
    return LegKinematics()


def test_leg_kinematics_and_gravity_equal_pinocchio(kin):
    rng = np.random.default_rng(3)
    lo, hi = go2.JOINT_RANGES[:, 0], go2.JOINT_RANGES[:, 1]
    for _ in range(50):
        q, dq, g = rng.uniform(lo, hi), rng.normal(size=12), rng.normal(size=3) * GRAVITY
        fast, ref = kin.compute(q, dq), kin.compute_pinocchio(q, dq)
        np.testing.assert_allclose(fast.foot_pos, ref.foot_pos, atol=1e-12)
        np.testing.assert_allclose(fast.jac, ref.jac, atol=1e-12)
        np.testing.assert_allclose(fast.foot_vel, ref.foot_vel, atol=1e-12)
        np.testing.assert_allclose(kin.leg_gravity(q, g), kin.leg_gravity_pinocchio(q, g), atol=1e-12)


def _reference_filter(est: KalmanEstimator):
    """The leg/IMU filter as in the module docstring, one axis at a time, gain recomputed every tick."""
    x, P = est.x.copy(), est.P.copy()
    A, b, H = est.A, est.b, est.H
    steps = int(est._status[3])

    def step(state: LowState, legs: LegState, contact):
        nonlocal x, P, steps
        steps += 1
        w = np.asarray(state.imu_gyro, float)
        q = np.asarray(state.imu_quat, float) / np.linalg.norm(state.imu_quat)
        qw, qx, qy, qz = q
        R = np.array([[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
                      [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
                      [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])
        acc = R @ (state.imu_accel - np.cross(w, np.cross(w, est.imu_pos))) - [0.0, 0.0, GRAVITY]
        rel = legs.foot_pos @ R.T
        vel_rel = (legs.foot_vel + np.cross(w, legs.foot_pos)) @ R.T
        xp = x @ A.T + acc[:, None] * b
        fv_world = vel_rel + xp[:, 1]
        slip = contact & (fv_world[:, 0] ** 2 + fv_world[:, 1] ** 2 > est.slip_gate ** 2)
        code = int(sum(1 << i for i in range(4) if contact[i]) + sum(16 << i for i in range(4) if slip[i]))
        gains = []
        for blk in range(2):
            Pp = A @ P[blk] @ A.T + np.diag(est._q_tab[code])
            S = H @ Pp @ H.T + np.diag(est._r_tab[code, blk])
            K = np.linalg.solve(S, H @ Pp).T  # P H^T S^-1 (S is ill-conditioned: no explicit inverse)
            P[blk] = Pp - K @ H @ Pp
            if steps % 64 == 0:  # the filter re-symmetrises P every 64 steps
                P[blk] = 0.5 * (P[blk] + P[blk].T)
            gains.append(K)
        for a in range(3):
            y = np.concatenate([rel[:, a], vel_rel[:, a], np.full(4, est.ground_z)])
            xp[a] += gains[0 if a < 2 else 1] @ (y - H @ xp[a])
        x = xp
        return x[:, 0].copy(), x[:, 1].copy(), slip

    return step


def _random_tick(rng, t, kin, contact_prob):
    q = go2.STAND_Q + 0.05 * rng.normal(size=12)
    dq = 0.1 * rng.normal(size=12)  # slow legs: mostly gripping feet (a slipping foot's velocity row is weak)
    quat = np.array([1.0, 0.02 * rng.normal(), 0.02 * rng.normal(), 0.2 * rng.normal()])
    contact = rng.random(4) < contact_prob
    state = LowState(q=q, dq=dq, tau_est=np.zeros(12), imu_quat=quat, imu_gyro=0.1 * rng.normal(size=3),
                     imu_accel=np.array([0.0, 0.0, GRAVITY]) + 0.3 * rng.normal(size=3), foot_force=np.zeros(4),
                     foot_contact=contact, tick=t, time=0.002 * t)
    return state, kin.compute(q, dq), contact


def test_kalman_kernel_equals_the_reference_filter(kin):
    rng = np.random.default_rng(0)
    est = KalmanEstimator(freeze_tol=0.0)
    state, legs, contact = _random_tick(rng, 0, kin, 1.0)
    est.update(state, legs, contact)  # initialises over the feet
    reference = _reference_filter(est)
    for t in range(1, 200):
        state, legs, contact = _random_tick(rng, t, kin, 0.6 if (t // 10) % 2 else 0.97)
        e = est.update(state, legs, contact)
        pos, vel, slip = reference(state, legs, contact)
        np.testing.assert_allclose(e.pos, pos, atol=1e-7)  # a 12x12 solve with 1e6 and 4e-6 variances
        np.testing.assert_allclose(e.vel, vel, atol=1e-7)
        assert (est.slipping == slip).all()


def test_kalman_gain_freezes_with_an_unchanged_contact_pattern(kin):
    rng = np.random.default_rng(1)
    frozen, exact = KalmanEstimator(), KalmanEstimator(freeze_tol=0.0)
    worst = 0.0
    for t in range(600):
        state, legs, _ = _random_tick(rng, t, kin, 1.0)
        state.imu_accel = np.array([0.0, 0.0, GRAVITY])
        state.imu_gyro = np.zeros(3)
        contact = np.ones(4, bool)
        a, b = frozen.update(state, legs, contact), exact.update(state, legs, contact)
        worst = max(worst, float(np.abs(a.pos - b.pos).max()))
    assert frozen._status[2] == 1 and exact._status[2] == 0
    assert frozen._status[3] < 100 < exact._status[3]  # covariance steps: the frozen filter stopped
    assert worst < 1e-4


def _reference_torques(kin, q, dq, R, pos, vel, omega, legs, stance, forces, p_des, v_des, kp, kd):
    """Gravity + J^T F per leg: stance F = -R^T f, swing F = Kp (p - p_foot) + Kd (v - v_foot) in the
    base frame, with the desired foot velocity taken relative to the rotating base."""
    tau = kin.leg_gravity_pinocchio(q, R.T @ [0.0, 0.0, -GRAVITY])
    for i in range(4):
        if stance[i]:
            F = -R.T @ forces[i]
        else:
            p_b = R.T @ (p_des[i] - pos)
            v_b = R.T @ (v_des[i] - vel) - np.cross(omega, p_b)
            F = kp * (p_b - legs.foot_pos[i]) + kd * (v_b - legs.foot_vel[i])
        tau[3 * i:3 * i + 3] += legs.jac[i].T @ F
    return np.clip(tau, -go2.TORQUE_LIMITS, go2.TORQUE_LIMITS)


def test_leg_torques_equal_the_reference(kin):
    rng = np.random.default_rng(2)
    q, dq = go2.STAND_Q + 0.1 * rng.normal(size=12), rng.normal(size=12)
    legs = kin.compute(q, dq)
    yaw = 0.4
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    pos, vel, omega = np.array([1.0, 2.0, 0.3]), np.array([0.3, -0.1, 0.0]), np.array([0.05, -0.02, 0.3])
    contact = np.array([True, False, False, True])  # a trot pair in stance
    loaded = contact.copy()
    feet_w = pos + legs.foot_pos @ R.T
    targets = feet_w + [0.1, 0.0, 0.0]
    start = feet_w.copy()
    forces = rng.normal(size=(4, 3)) * 20 + [0.0, 0.0, 70.0]
    kp, kd = np.array([300.0, 300.0, 300.0]), np.array([8.0, 8.0, 8.0])
    s, T, h = 0.3, 0.2, 0.08
    # the minimum-jerk swing at s (x/y quintic, z rising half)
    b, db = s ** 3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2 / T
    u = 2 * s
    bz, dbz = u ** 3 * (10 - 15 * u + 6 * u * u), 60 * u * u * (1 - u) ** 2 / T
    apex = np.maximum(start[:, 2], targets[:, 2]) + h
    p_des = start + (targets - start) * b
    p_des[:, 2] = start[:, 2] + (apex - start[:, 2]) * bz
    v_des = (targets - start) * db
    v_des[:, 2] = (apex - start[:, 2]) * dbz
    expected = _reference_torques(kin, q, dq, R, pos, vel, omega, legs, contact & loaded, forces, p_des, v_des, kp, kd)
    tau, kd_out, dq_out = np.empty(12), np.empty(12), np.empty(12)
    swing_force, err, effort, accel = np.zeros((4, 2)), np.zeros(4), np.zeros(4), np.zeros(3)
    args = (q, dq, R, pos, vel, omega, legs.foot_pos, legs.foot_vel, legs.jac, contact, loaded, feet_w, targets.copy(),
            start, np.full(4, s), T, h, 0.2, forces, kp, kd)
    tail = (0.0, 0.0, go2.TORQUE_LIMITS, 0.0, GRAVITY, 15.0, kernels.SIDES, kernels.LEG_LENGTHS, kernels.COM_HIP,
            kernels.COM_THIGH, kernels.COM_CALF, kernels.LINK_MASSES, tau, kd_out, dq_out, swing_force, err, effort, accel)
    assert not kernels.leg_torques(*args, False, *tail)
    np.testing.assert_allclose(tau, expected, atol=1e-9)
    assert (kd_out == 0).all() and (dq_out == 0).all()
    np.testing.assert_allclose(accel, (forces[0] + forces[3]) / 15.0 - [0.0, 0.0, GRAVITY])
    assert err[0] == err[3] == 0.0 and err[1] > 0.0 and effort[2] > 0.0
    # with the swing damping's diagonal on the boards the torque keeps only the off-diagonal part:
    # tau_board + kd_board (dq_des - dq) equals the all-in-torque command at this dq
    assert kernels.leg_torques(*args, True, *tail)
    np.testing.assert_allclose(tau + kd_out * (dq_out - dq), expected, atol=1e-9)
