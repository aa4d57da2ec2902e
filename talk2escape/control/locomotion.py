"""The locomotion controller: LowState in, LowCmd out, every 500 Hz tick.

Usage (simulation or hardware alike)::

    ctrl = LocomotionController(cfg.locomotion)
    ctrl.stand_up()                      # only needed when the robot starts lying down
    ctrl.set_command(vx=0.5, vy=0.0, wz=0.0)
    while True:
        state = robot.read_state()
        robot.write_command(ctrl.update(state))
        robot.step()

Modes: ``passive`` (joint damping only, waiting for :meth:`stand_up`), ``stand_up`` (joint-space
minimum-jerk interpolation from the current pose to ``go2.STAND_Q``), ``balance`` (convex MPC with
the stand or trot gait) and ``fallen`` (joint damping after roll/pitch exceeded ``fall_angle``).

In ``balance`` every leg is torque controlled: stance legs ``tau = g_leg(q) - J^T R^T f`` with the
MPC's ground-reaction force ``f``; swing legs ``tau = g_leg(q) + J^T (Kp e + Kd de)`` along a
minimum-jerk swing towards a Raibert foothold. All torques are clipped to the motor limits.
"""

from __future__ import annotations

import math
import time

import numpy as np

from talk2escape.config import LocomotionConfig
from talk2escape.control.estimation import BaseEstimate, make_estimator
from talk2escape.control.gait import NOMINAL_FOOT_XY, GaitScheduler, SwingTrajectory, min_jerk, raibert_foothold
from talk2escape.control.kinematics import GRAVITY, LegKinematics
from talk2escape.control.mpc import ConvexMpc
from talk2escape.robot import go2
from talk2escape.robot.interface import LowCmd, LowState

TICK = 0.002


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class LocomotionController:
    """Stand up, stand, trot and follow (vx, vy, wz) body-frame velocity commands."""

    def __init__(self, cfg: LocomotionConfig | None = None, dt: float = TICK):
        self.cfg = cfg = cfg or LocomotionConfig()
        self.dt = dt
        self.kin = LegKinematics(cfg.payload_mass)
        mass, com, inertia = self.kin.composite_inertia(go2.STAND_Q)
        self.mass, self.com_b = mass, com
        self.mpc = ConvexMpc(mass, inertia * cfg.inertia_scale, horizon=cfg.mpc_horizon, dt=cfg.mpc_dt, mu=cfg.mu,
                             fz_max=cfg.fz_max, q_weights=cfg.q_weights, r_weight=cfg.r_weight,
                             max_iter=cfg.osqp_max_iter, eps=cfg.osqp_eps,
                             terminal_weight=cfg.terminal_weight)
        self.gait = GaitScheduler(cfg.gait_period, "stand")
        self.estimator = make_estimator(cfg.estimator, dt, accel_noise=cfg.kf_accel_noise,
                                        foot_vel_noise=cfg.kf_foot_vel_noise) if cfg.estimator == "kalman" \
            else make_estimator(cfg.estimator, dt)
        self.ground_z = go2.FOOT_RADIUS  # foot-centre height of a foot on the ground (estimator frame)
        self.swing_kp = np.asarray(cfg.swing_kp, float)
        self.swing_kd = np.asarray(cfg.swing_kd, float)
        self.mode = "init"
        self.command = np.zeros(3)  # vx, vy (body frame), wz
        self.command_smooth = np.zeros(3)
        self.gait_request = "auto"
        self.estimate: BaseEstimate | None = None
        self.forces = np.zeros((4, 3))  # last MPC forces (world), Unitree foot order
        self.mpc_ms: list[float] = []  # build + solve time per MPC cycle
        self.mpc_status: str = ""
        self.tau = np.zeros(12)
        self._ticks = 0
        self._ticks_since_mpc = 10 ** 6
        self._mode_t0 = 0.0
        self._q0 = None
        self._prev_contact = np.ones(4, bool)
        self._prev_loaded = np.ones(4, bool)
        self._swing: list[SwingTrajectory | None] = [None] * 4
        self._targets = np.zeros((4, 3))
        self._yaw = 0.0  # unwrapped yaw
        self._yaw_raw = 0.0
        self._yaw_des = 0.0
        self._p_des = np.zeros(3)
        self._force_mpc = True
        self.accel_bias = np.zeros(3)  # disturbance observer: unmodelled trunk acceleration, world
        self._prev_vel: np.ndarray | None = None
        self._applied_accel = np.zeros(3)

    # ---- commands ------------------------------------------------------------------------------
    def set_command(self, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> None:
        """Body-frame velocity command (m/s, m/s, rad/s), clipped to the configured limits."""
        c = self.cfg
        self.command = np.array([np.clip(vx, -c.max_vx, c.max_vx), np.clip(vy, -c.max_vy, c.max_vy),
                                 np.clip(wz, -c.max_wz, c.max_wz)], float)

    def set_gait(self, name: str) -> None:
        """``auto`` (trot while commanded to move, stand otherwise), ``stand`` or ``trot`` (trot in place too)."""
        if name not in ("auto", "stand", "trot"):
            raise ValueError(f"unknown gait {name!r} (auto | stand | trot)")
        self.gait_request = name

    def stand_up(self) -> None:
        """Rise from whatever pose (lying) to the standing posture, then balance under the MPC."""
        if self.mode in ("balance", "stand_up"):
            return
        self.mode = "stand_up_pending"

    def stop(self) -> None:
        """Zero velocity command; the auto gait settles into standing."""
        self.set_command(0.0, 0.0, 0.0)

    # ---- the 500 Hz tick -----------------------------------------------------------------------
    def update(self, state: LowState) -> LowCmd:
        legs = self.kin.compute(state.q, state.dq)
        plan_contact = self.gait.contact() if self.mode == "balance" else np.ones(4, bool)
        est = self.estimator.update(state, legs, np.asarray(state.foot_contact, bool) & plan_contact)
        self.estimate = est
        yaw = float(est.rpy[2])
        self._yaw += _wrap(yaw - self._yaw_raw)
        self._yaw_raw = yaw
        self._ticks += 1
        if self.mode == "init":
            height = -float(np.min((legs.foot_pos @ est.R.T)[:, 2]))
            standing = bool(np.all(state.foot_contact)) and height > 0.18
            self._enter("balance" if standing else "passive", state)
        if self.mode == "stand_up_pending":
            self._enter("stand_up", state)
        if self.mode in ("balance", "stand_up") and max(abs(est.rpy[0]), abs(est.rpy[1])) > self.cfg.fall_angle:
            self._enter("fallen", state)
        if self.mode in ("passive", "fallen"):
            return LowCmd(kd=np.full(12, 1.0))
        if self.mode == "stand_up":
            return self._stand_up(state)
        return self._balance(state, legs, est)

    def _enter(self, mode: str, state: LowState) -> None:
        self.mode = mode
        self._mode_t0 = state.time
        self._q0 = np.asarray(state.q, float).copy()
        if mode == "balance":
            est = self.estimate
            self._p_des = est.pos.copy()
            self._yaw_des = self._yaw
            self.gait = GaitScheduler(self.cfg.gait_period, "stand")
            self._prev_contact = np.ones(4, bool)
            self.command_smooth[:] = 0.0
            self._force_mpc = True
            self.accel_bias = np.zeros(3)
            self._prev_vel = None

    def _stand_up(self, state: LowState) -> LowCmd:
        c = self.cfg
        t = state.time - self._mode_t0
        s, _ = min_jerk(t / c.stand_up_time)
        q_des = self._q0 + (go2.STAND_Q - self._q0) * s
        if t > c.stand_up_time + 0.3 and np.all(state.foot_contact):
            self._enter("balance", state)
        return LowCmd(q=q_des, kp=np.full(12, c.stand_up_kp), kd=np.full(12, c.stand_up_kd))

    # ---- balance: gait + MPC + leg control -------------------------------------------------------
    def _balance(self, state: LowState, legs, est: BaseEstimate) -> LowCmd:
        c, dt = self.cfg, self.dt
        # command ramp
        lim = np.array([c.lin_accel_limit, c.lin_accel_limit, c.yaw_accel_limit]) * dt
        self.command_smooth += np.clip(self.command - self.command_smooth, -lim, lim)
        vx, vy, wz = self.command_smooth
        # gait selection
        moving_cmd = np.abs(self.command[:2]).max() > 0.02 or abs(self.command[2]) > 0.05
        still = np.abs(self.command_smooth).max() < 0.02 and np.linalg.norm(est.vel[:2]) < 0.15
        if self.gait_request == "trot" or (self.gait_request == "auto" and (moving_cmd or not still)):
            want = "trot"
        else:
            want = "stand"
        if want != self.gait.name:
            self.gait.set_gait(want)
        self.gait.advance(dt)
        contact = self.gait.contact()
        measured = np.asarray(state.foot_contact, bool)
        stance_s = self.gait.stance_progress()
        # a planned stance foot that has not touched down yet keeps reaching down and gets no force
        loaded = contact & (measured | (stance_s > c.late_contact_phase))
        liftoff = self._prev_contact & ~contact
        touchdown = contact & ~self._prev_contact
        self._prev_contact = contact

        R = est.R
        pos, vel = est.pos, est.vel
        w_world = R @ est.omega_body
        Rz = _rotz(self._yaw)
        v_des = Rz @ np.array([vx, vy, 0.0])
        # integrated desired position / yaw, clamped near the estimate (an integral action on velocity)
        self._p_des[:2] += v_des[:2] * dt
        err = self._p_des[:2] - pos[:2]
        n = np.linalg.norm(err)
        if n > c.max_pos_error:
            self._p_des[:2] = pos[:2] + err * (c.max_pos_error / n)
        self._yaw_des += wz * dt
        self._yaw_des = self._yaw + float(np.clip(self._yaw_des - self._yaw, -c.max_yaw_error, c.max_yaw_error))

        feet_w = pos + legs.foot_pos @ R.T  # (4, 3)
        # swing bookkeeping and footholds
        swing_s = self.gait.swing_progress()
        t_sw, t_st = self.gait.swing_time, self.gait.stance_time
        for i in np.flatnonzero(liftoff):
            self._swing[i] = SwingTrajectory(start=feet_w[i].copy(), height=c.step_height)
        for i in range(4):
            if contact[i]:
                continue
            if self._swing[i] is None:
                self._swing[i] = SwingTrajectory(start=feet_w[i].copy(), height=c.step_height)
            t_rem = (1.0 - swing_s[i]) * t_sw
            hip_b = np.array([NOMINAL_FOOT_XY[i, 0], NOMINAL_FOOT_XY[i, 1], 0.0])
            p_hip_td = pos + v_des * t_rem + _rotz(self._yaw + wz * t_rem) @ hip_b
            r_hip = Rz @ hip_b
            v_hip = vel + np.cross(w_world, r_hip)
            v_hip_des = v_des + np.array([-wz * r_hip[1], wz * r_hip[0], 0.0])
            xy = raibert_foothold(p_hip_td, v_hip, v_hip_des, t_st, c.raibert_k, c.body_height, v_des, wz)
            self._targets[i] = (xy[0], xy[1], self.ground_z - c.touchdown_depth)

        # disturbance observer: measured trunk acceleration minus what the applied forces explain
        if c.disturbance_tau > 0.0 and self._prev_vel is not None:
            a_meas = (vel - self._prev_vel) / dt
            alpha = dt / c.disturbance_tau
            self.accel_bias += alpha * (a_meas - self._applied_accel - self.accel_bias)
            np.clip(self.accel_bias, -c.disturbance_max, c.disturbance_max, out=self.accel_bias)
        self._prev_vel = vel.copy()

        # MPC, at its rate and at every contact change
        self._ticks_since_mpc += 1
        new_load = loaded & ~self._prev_loaded
        self._prev_loaded = loaded
        if (self._force_mpc or self._ticks_since_mpc >= c.mpc_every_ticks or liftoff.any() or touchdown.any()
                or new_load.any()):
            self._run_mpc(est, feet_w, contact, loaded, v_des, wz)
            self._ticks_since_mpc = 0
            self._force_mpc = False

        # leg torques
        g_base = R.T @ np.array([0.0, 0.0, -GRAVITY])
        tau = self.kin.leg_gravity(state.q, g_base)
        kd = np.zeros(12)
        for i in range(4):
            J = legs.jac[i]
            sl = slice(3 * i, 3 * i + 3)
            if contact[i] and loaded[i]:
                tau[sl] -= J.T @ (R.T @ self.forces[i])
                kd[sl] = c.stance_kd
            elif contact[i]:
                # late touchdown: hold the foothold in x/y (world) and keep reaching down slowly
                target = self._targets[i] if self._swing[i] is not None else feet_w[i]
                p_b = R.T @ (np.array([target[0], target[1], feet_w[i, 2]]) - pos)
                v_b = R.T @ (np.array([0.0, 0.0, -c.touchdown_speed]) - vel) - np.cross(est.omega_body, p_b)
                F = self.swing_kp * (p_b - legs.foot_pos[i]) + self.swing_kd * (v_b - legs.foot_vel[i])
                tau[sl] += J.T @ F
            else:
                p_w, v_w = self._swing[i].evaluate(float(swing_s[i]), self._targets[i], t_sw)
                p_b = R.T @ (p_w - pos)
                v_b = R.T @ (v_w - vel) - np.cross(est.omega_body, p_b)
                F = self.swing_kp * (p_b - legs.foot_pos[i]) + self.swing_kd * (v_b - legs.foot_vel[i])
                tau[sl] += J.T @ F
        # motor/joint friction feed-forward (viscous + smoothed Coulomb)
        dq = np.asarray(state.dq, float)
        tau += c.joint_damping_comp * dq + c.joint_friction_comp * np.tanh(dq / 0.05)
        self.tau = np.clip(tau, -go2.TORQUE_LIMITS, go2.TORQUE_LIMITS)
        f_applied = (self.forces * (contact & loaded)[:, None]).sum(axis=0)
        self._applied_accel = f_applied / self.mass + np.array([0.0, 0.0, -GRAVITY])
        return LowCmd(q=np.zeros(12), dq=np.zeros(12), kp=np.zeros(12), kd=kd, tau=self.tau)

    def _run_mpc(self, est: BaseEstimate, feet_w: np.ndarray, contact_now: np.ndarray, loaded: np.ndarray,
                 v_des: np.ndarray, wz: float) -> None:
        t0 = time.perf_counter()
        c = self.cfg
        N, h = c.mpc_horizon, c.mpc_dt
        sched = self.gait.schedule(N, h)  # (N, 4), row k: step acting from t + k h
        R = est.R
        x0 = np.concatenate([[est.rpy[0], est.rpy[1], self._yaw], est.pos, R @ est.omega_body, est.vel])
        k = np.arange(1, N + 1)
        yaw_ref = self._yaw_des + wz * h * k
        # reference positions: integrate the rotating commanded velocity
        vx, vy, _ = self.command_smooth
        yaw_steps = self._yaw_des + wz * h * np.arange(N)
        vxw = np.cos(yaw_steps) * vx - np.sin(yaw_steps) * vy
        vyw = np.sin(yaw_steps) * vx + np.cos(yaw_steps) * vy
        x_ref = np.zeros((N, 12))
        x_ref[:, 2] = yaw_ref
        x_ref[:, 3] = self._p_des[0] + np.cumsum(vxw) * h
        x_ref[:, 4] = self._p_des[1] + np.cumsum(vyw) * h
        x_ref[:, 5] = c.body_height
        x_ref[:, 8] = wz
        x_ref[:, 9] = np.concatenate([vxw[1:], vxw[-1:]])
        x_ref[:, 10] = np.concatenate([vyw[1:], vyw[-1:]])
        # lever arms CoM -> foot at each step the force acts (step k uses the state x_k)
        # base position at x_k along the commanded motion from where the base is now (not from p_des)
        p_k = np.empty((N, 3))
        p_k[:, 0] = est.pos[0] + np.concatenate([[0.0], np.cumsum(vxw[:-1]) * h])
        p_k[:, 1] = est.pos[1] + np.concatenate([[0.0], np.cumsum(vyw[:-1]) * h])
        p_k[:, 2] = est.pos[2]
        p_k[1:, 2] = c.body_height
        yaw_k = np.concatenate([[self._yaw], yaw_ref[:-1]])
        cy, sy = np.cos(yaw_k), np.sin(yaw_k)
        com_w = p_k.copy()
        com_w[:, 0] += cy * self.com_b[0] - sy * self.com_b[1]
        com_w[:, 1] += sy * self.com_b[0] + cy * self.com_b[1]
        com_w[:, 2] += self.com_b[2]
        same_stance = np.logical_and.accumulate(sched, axis=0) & contact_now[None, :]
        # feet that land again later: under the hip at that step, ahead by half a stance of travel
        nom = np.zeros((N, 4, 3))
        nx, ny = NOMINAL_FOOT_XY[:, 0], NOMINAL_FOOT_XY[:, 1]
        nom[:, :, 0] = p_k[:, 0:1] + cy[:, None] * nx - sy[:, None] * ny
        nom[:, :, 1] = p_k[:, 1:2] + sy[:, None] * nx + cy[:, None] * ny
        nom[:, :, 2] = self.ground_z
        nom[:, :, 0] += 0.5 * self.gait.stance_time * vxw[:, None]
        nom[:, :, 1] += 0.5 * self.gait.stance_time * vyw[:, None]
        feet = np.where(same_stance[:, :, None], feet_w[None], np.where(~contact_now[None, :, None],
                                                                         self._targets[None], nom))
        r = feet - com_w[:, None, :]
        sched = sched.copy()
        sched[0] &= loaded
        sol = self.mpc.solve(x0, x_ref, r, sched, accel_bias=self.accel_bias)
        self.forces = sol.first.copy()
        self.mpc_status = sol.status
        self.mpc_ms.append((time.perf_counter() - t0) * 1e3)
