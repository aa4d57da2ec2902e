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
minimum-jerk interpolation from the current pose to the standing posture of ``body_height``),
``balance`` (convex MPC with the stand or trot gait), ``fallen`` (joint damping after roll/pitch
exceeded ``fall_angle`` or the trunk sank below ``fall_height``) and, with :attr:`fall_recovery` on, ``recovering`` (the recovery
stand of control/recovery.py: damping, roll onto the belly, fold the legs; then ``stand_up``). A
recovery that runs out of moves leaves the controller ``fallen`` with :attr:`recovery_failed` set.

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
from talk2escape.control.gait import NOMINAL_FOOT_XY, GaitScheduler, min_jerk
from talk2escape.control import kernels
from talk2escape.control.kernels import leg_torques
from talk2escape.control.kinematics import GRAVITY, LegKinematics
from talk2escape.control.mpc import ConvexMpc
from talk2escape.control.recovery import BELLY_PITCH, BELLY_ROLL, next_moves
from talk2escape.control.slip import SlipMonitor
from talk2escape.robot import go2
from talk2escape.robot.interface import LowCmd, LowState

TICK = 0.002


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def cross_rows(w: np.ndarray, r: np.ndarray) -> np.ndarray:
    """w x r_i for one 3-vector w and rows r (L, 3)."""
    out = np.empty_like(r)
    out[:, 0] = w[1] * r[:, 2] - w[2] * r[:, 1]
    out[:, 1] = w[2] * r[:, 0] - w[0] * r[:, 2]
    out[:, 2] = w[0] * r[:, 1] - w[1] * r[:, 0]
    return out


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


_KERNELS_LOADED = False


def _load_kernels(cfg: LocomotionConfig, dt: float) -> None:
    """Run a throwaway controller through a few standing and trotting ticks, once per process: the
    first call of each compiled kernel loads its machine code (tens of ms), which must not land in
    the first ticks of a real-time loop (the DDS controller runs at 500 Hz)."""
    global _KERNELS_LOADED
    if _KERNELS_LOADED:
        return
    _KERNELS_LOADED = True
    # the Kalman estimator whatever the caller configured: a ground-truth one needs feeding, and the
    # compiled estimator step is what is to be loaded
    ctrl = LocomotionController(cfg.model_copy(update={"estimator": "kalman"}), dt)
    for tick in range(40):
        state = LowState(q=go2.STAND_Q.copy(), dq=np.zeros(12), tau_est=np.zeros(12),
                         imu_quat=np.array([1.0, 0.0, 0.0, 0.0]), imu_gyro=np.zeros(3),
                         imu_accel=np.array([0.0, 0.0, GRAVITY]), foot_force=np.full(4, 40.0),
                         foot_contact=np.ones(4, bool), tick=tick, time=tick * dt)
        ctrl.update(state)
        if tick == 10:
            ctrl.set_command(0.3, 0.0, 0.2)  # trot: swing legs, footholds, the MPC with swing feet


def stand_posture(kin: LegKinematics, height: float) -> np.ndarray:
    """Joint angles (Unitree order) that hold the base ``height`` above flat ground, each foot under its
    hip (thigh theta, knee -2 theta): where the stand-up ends, so that the MPC takes over at its reference
    height instead of lifting the trunk the rest of the way (seconds, with a light height weight)."""
    lo, hi = 0.42, 1.36  # thigh angles whose knee (-2 theta) is inside the Go2's knee range

    def base_height(theta: float) -> float:
        feet = kin.compute(np.array([0.0, theta, -2.0 * theta] * 4)).foot_pos
        return -float(np.mean(feet[:, 2])) + go2.FOOT_RADIUS

    if not base_height(hi) <= height <= base_height(lo):
        raise ValueError(f"locomotion.body_height: {height:g} m is outside the Go2's legs "
                         f"({base_height(hi):.3f}..{base_height(lo):.3f} m)")
    for _ in range(40):  # bisection: the height falls as the legs fold (theta grows)
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if base_height(mid) > height else (lo, mid)
    theta = 0.5 * (lo + hi)
    return np.array([0.0, theta, -2.0 * theta] * 4)


class LocomotionController:
    """Stand up, stand, trot and follow (vx, vy, wz) body-frame velocity commands."""

    def __init__(self, cfg: LocomotionConfig | None = None, dt: float = TICK):
        self.cfg = cfg = cfg or LocomotionConfig()
        self.dt = dt
        self.kin = LegKinematics(cfg.payload_mass)
        self.stand_q = stand_posture(self.kin, cfg.body_height)
        mass, com, inertia = self.kin.composite_inertia(go2.STAND_Q)
        self.mass, self.com_b = mass, com
        self.mpc = ConvexMpc(mass, inertia * cfg.inertia_scale, horizon=cfg.mpc_horizon, dt=cfg.mpc_dt, mu=cfg.mu,
                             fz_max=cfg.fz_max, q_weights=cfg.q_weights, r_weight=cfg.r_weight,
                             max_iter=cfg.osqp_max_iter, eps=cfg.osqp_eps,
                             terminal_weight=cfg.terminal_weight)
        self.gait = GaitScheduler(cfg.gait_period, "stand")
        self.estimator = make_estimator(cfg.estimator, dt, accel_noise=cfg.kf_accel_noise,
                                        foot_vel_noise=cfg.kf_foot_vel_noise,
                                        freeze_tol=cfg.kf_gain_freeze_tol, slip_gate=cfg.kf_slip_gate,
                                        slip_noise=cfg.kf_slip_noise) if cfg.estimator == "kalman" \
            else make_estimator(cfg.estimator, dt, slip_gate=cfg.kf_slip_gate)
        self.slip = SlipMonitor(cfg, dt)
        self.ground_z = go2.FOOT_RADIUS  # foot-centre height of a foot on the ground (estimator frame)
        self.swing_kp = np.asarray(cfg.swing_kp, float)
        self.swing_kd = np.asarray(cfg.swing_kd, float)
        self.mode = "init"
        self.command = np.zeros(3)  # vx, vy (body frame), wz
        # trunk attitude held while balancing (roll, pitch, yaw offset), rad: the sport API's Euler
        self.orientation_offset = np.zeros(3)
        self.command_smooth = np.zeros(3)
        self.gait_request = "auto"
        self.estimate: BaseEstimate | None = None
        self.forces = np.zeros((4, 3))  # last MPC forces (world), Unitree foot order
        self.mpc_ms: list[float] = []  # build + solve time per MPC cycle (wall clock)
        self.mpc_cpu_ms: list[float] = []  # the same in CPU time of this thread (no preemption by other load)
        self.mpc_status: str = ""
        self.tau = np.zeros(12)
        self._ticks = 0
        self._ticks_since_mpc = 10 ** 6
        self._mode_t0 = 0.0
        self._q0 = None
        # per-leg flags as plain lists of bools: 4-element numpy boolean logic costs microseconds an
        # operation, far more than the arithmetic at 500 Hz
        self._prev_contact = np.ones(4, bool)
        self._prev_loaded = np.ones(4, bool)
        self._zeros12 = np.zeros(12)
        self._leg_consts = (kernels.SIDES, kernels.LEG_LENGTHS, kernels.COM_HIP, kernels.COM_THIGH, kernels.COM_CALF,
                            kernels.LINK_MASSES)
        self._swing_start = np.zeros((4, 3))
        self._swing_active = np.zeros(4, bool)
        self._targets = np.zeros((4, 3))
        self._yaw = 0.0  # unwrapped yaw
        self._yaw_raw = 0.0
        self._yaw_des = 0.0
        self._p_des = np.zeros(3)
        self._force_mpc = True
        self.accel_bias = np.zeros(3)  # disturbance observer: unmodelled trunk acceleration, world
        self._prev_vel = np.zeros(3)  # the last tick's estimated velocity (disturbance observer)
        self._have_prev_vel = False
        self._applied_accel = np.zeros(3)
        # falls and the recovery stand
        self.fall_recovery = bool(cfg.fall_recovery)  # None in the config: off unless the caller turns it on
        self.falls = 0
        self.recoveries = 0
        self.recovery_failed = False
        self.recovery_phase = ""
        self._low_since: float | None = None
        # leg touching an obstacle (unexpected swing effort) and the back-off
        self.swing_effort = np.zeros(4)  # N, horizontal feedback force per swing leg
        self.swing_error = np.zeros(4)  # m, horizontal swing tracking error per swing leg
        self.leg_contact = np.zeros(4, bool)
        self.leg_contacts = 0
        self._swing_force = np.zeros((4, 2))
        self._leg_count = [0] * 4
        self._backoff_v = np.zeros(2)
        self._backoff_until = -math.inf
        self._t_now = 0.0
        self._fall_t = 0.0
        self._moves: list[tuple[np.ndarray, float]] = []
        self._move_t0 = 0.0
        self._move_q0 = np.zeros(12)
        self._roll_moves = 0
        self._recovering_stand = False
        _load_kernels(cfg, dt)

    # ---- commands ------------------------------------------------------------------------------
    def set_command(self, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> None:
        """Body-frame velocity command (m/s, m/s, rad/s), clipped to the configured limits."""
        c = self.cfg
        # min/max on floats: np.clip on scalars costs more than the rest of the call (every tracker tick)
        self.command = np.array([min(max(float(vx), -c.max_vx), c.max_vx), min(max(float(vy), -c.max_vy), c.max_vy),
                                 min(max(float(wz), -c.max_wz), c.max_wz)], float)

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

    @property
    def recovering(self) -> bool:
        """Down and getting up again (damping before the recovery, the recovery stand, its stand-up)."""
        return (self.mode == "fallen" and self.fall_recovery and not self.recovery_failed) or \
            self.mode == "recovering" or self._recovering_stand

    @property
    def slipping(self) -> bool:
        """A stance foot slipped within the last ``slip_hold_s``: the MPC assumes ``slip_mu``; slow down."""
        return self.slip.slipping

    def recover(self) -> None:
        """The recovery stand now, from whatever pose (on the back, a side, the belly): roll over, fold the
        legs, stand up, balance. What ``fall_recovery`` does by itself after a fall; this is the explicit
        request (the Go2 sport API's RecoveryStand)."""
        if self.mode in ("balance", "stand_up", "stand_up_pending", "recovering"):
            return
        self.recovery_failed = False
        self._roll_moves = 0
        self._moves = []
        self.recovery_phase = "start"
        self.mode = "recover_pending"

    def stop(self) -> None:
        """Zero velocity command; the auto gait settles into standing."""
        self.set_command(0.0, 0.0, 0.0)

    # ---- the 500 Hz tick -----------------------------------------------------------------------
    def update(self, state: LowState) -> LowCmd:
        legs = self.kin.compute(state.q, state.dq)
        plan_contact = self.gait.contact() if self.mode == "balance" else np.ones(4, bool)
        est = self.estimator.update(state, legs, np.asarray(state.foot_contact, bool) & plan_contact)
        self.estimate = est
        # R r_i of every foot (world-aligned, from the base): the estimator has it for this tick already
        feet_rel = getattr(self.estimator, "feet_rel", None)
        if feet_rel is None:
            feet_rel = legs.foot_pos @ est.R.T
        self._feet_rel = feet_rel
        yaw = float(est.rpy[2])
        self._yaw += _wrap(yaw - self._yaw_raw)
        self._yaw_raw = yaw
        self._ticks += 1
        if self.mode == "init":
            height = -min(feet_rel[:, 2].tolist())
            standing = bool(np.all(state.foot_contact)) and height > 0.18
            self._enter("balance" if standing else "passive", state)
        if self.mode == "stand_up_pending":
            self._enter("stand_up", state)
        if self.mode == "recover_pending":
            self._enter("recovering", state)
        if self.mode in ("balance", "stand_up") and (max(abs(est.rpy[0]), abs(est.rpy[1])) > self.cfg.fall_angle
                                                     or self._sunk(state, legs, est)):
            self.falls += 1
            self._fall_t = state.time
            self._recovering_stand = False
            self._enter("fallen", state)
        if self.mode == "fallen" and self.fall_recovery and not self.recovery_failed:
            still = float(np.linalg.norm(state.imu_gyro)) < self.cfg.recovery_settle_rate
            waited = state.time - self._mode_t0 - self.cfg.recovery_damping_s
            if waited >= 0.0 and (still or waited >= self.cfg.recovery_settle_max_s):
                self._roll_moves = 0
                self._moves = []
                self.recovery_phase = "start"
                self._enter("recovering", state)
        if self.mode == "recovering":
            return self._recover(state, est)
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
            self._have_prev_vel = False
            self.slip.reset()

    def _sunk(self, state: LowState, legs, est: BaseEstimate) -> bool:
        """The trunk has sat down (a fall without much tilt): lower than fall_height over its lowest foot."""
        c = self.cfg
        if self.mode != "balance" or c.fall_height <= 0.0:
            self._low_since = None
            return False
        height = -min(self._feet_rel[:, 2].tolist())
        if height >= c.fall_height:
            self._low_since = None
            return False
        if self._low_since is None:
            self._low_since = state.time
        return state.time - self._low_since >= c.fall_height_s

    def _recover(self, state: LowState, est: BaseEstimate) -> LowCmd:
        """The recovery stand, one joint-space move at a time (control/recovery.py)."""
        c = self.cfg
        if self.recovery_phase == "start":
            self._hold_q = np.asarray(state.q, float).copy()
            self._move_t0 = state.time
            self.recovery_phase = "settle"
        if self._moves and state.time - self._move_t0 >= self._moves[0][1]:
            self._moves.pop(0)
            self._move_t0 = state.time
            self._move_q0 = np.asarray(state.q, float).copy()
        if not self._moves:
            # judge the pose only once the trunk has stopped rolling (or after recovery_settle_max_s)
            still = float(np.linalg.norm(state.imu_gyro)) < c.recovery_settle_rate
            if not still and state.time - self._move_t0 < c.recovery_settle_max_s:
                return LowCmd(q=self._hold_q, kp=np.full(12, c.recovery_kp), kd=np.full(12, c.recovery_kd))
            belly = abs(est.rpy[0]) <= BELLY_ROLL and abs(est.rpy[1]) <= BELLY_PITCH
            if self.recovery_phase == "fold" and belly:  # folded on the belly: stand up from here
                self._recovering_stand = True
                # the tumble left the leg odometry's velocity and feet meaningless: restart it where it is
                self.estimator.reset(pos=tuple(est.pos))
                self._enter("stand_up", state)
                return self._stand_up(state)
            if self._roll_moves >= c.recovery_max_moves:
                self.recovery_failed = True
                self.recovery_phase = "failed"
                self._enter("fallen", state)
                return LowCmd(kd=np.full(12, 1.0))
            self.recovery_phase, self._moves = next_moves(float(est.rpy[0]), float(est.rpy[1]))
            self._roll_moves += self.recovery_phase != "fold"
            self._move_t0 = state.time
            self._move_q0 = np.asarray(state.q, float).copy()
        target, seconds = self._moves[0]
        s, _ = min_jerk((state.time - self._move_t0) / (0.5 * seconds))
        q_des = self._move_q0 + (target - self._move_q0) * s
        self._hold_q = target
        return LowCmd(q=q_des, kp=np.full(12, c.recovery_kp), kd=np.full(12, c.recovery_kd))

    def _stand_up(self, state: LowState) -> LowCmd:
        c = self.cfg
        t = state.time - self._mode_t0
        t_up = c.recovery_stand_up_time if self._recovering_stand else c.stand_up_time
        s, _ = min_jerk(t / t_up)
        q_des = self._q0 + (self.stand_q - self._q0) * s
        if t > t_up + 0.3 and np.all(state.foot_contact):
            if self._recovering_stand:
                self._recovering_stand = False
                self.recoveries += 1
                self.recovery_phase = ""
            self._enter("balance", state)
        return LowCmd(q=q_des, kp=np.full(12, c.stand_up_kp), kd=np.full(12, c.stand_up_kd))

    # ---- balance: gait + MPC + leg control -------------------------------------------------------
    def _balance(self, state: LowState, legs, est: BaseEstimate) -> LowCmd:
        c, dt = self.cfg, self.dt
        measured = np.asarray(state.foot_contact, bool)
        # slip check on the stance the estimator just used (the plan before this tick's advance)
        stance_now = self.gait.contact() & self._prev_loaded & measured
        est_slip = getattr(self.estimator, "foot_vel_world", None)
        if est_slip is not None:
            self.slip.update(state.time, est_slip, stance_now, self.gait.stance_progress(), self.forces[:, 2],
                             state.foot_force)
        # command ramp (acceleration limits); slower right after a slip
        cs = self.command_smooth
        cmd = self.command.tolist()
        self._t_now = state.time
        if self.backing_off:  # a leg touched something: step away from it, the command waits
            cmd = [float(self._backoff_v[0]), float(self._backoff_v[1]), 0.0]
        sl, sw = self.slip.speed_scale, self.slip.yaw_scale
        cs_l = cs.tolist()
        for j, lim, scale in ((0, c.lin_accel_limit, sl), (1, c.lin_accel_limit, sl), (2, c.yaw_accel_limit, sw)):
            step = lim * dt
            cs_l[j] += min(step, max(-step, cmd[j] * scale - cs_l[j]))
        cs[:] = cs_l
        vx, vy, wz = cs_l
        # gait selection
        moving_cmd = max(abs(cmd[0]), abs(cmd[1])) > 0.02 or abs(cmd[2]) > 0.05
        vel = est.vel
        still = max(abs(vx), abs(vy), abs(wz)) < 0.02 and math.hypot(vel[0], vel[1]) < 0.15
        trot = self.gait_request == "trot" or (self.gait_request == "auto" and (moving_cmd or not still))
        want = "trot" if trot else "stand"
        if want != self.gait.name:
            self.gait.set_gait(want)
        self.gait.advance(dt)
        contact = self.gait.contact()
        loaded, v_des, feet_w = np.empty(4, bool), np.empty(3), np.empty((4, 3))
        R, pos = est.R, est.pos
        self._yaw_des, contact_event = kernels.balance_references(
            contact, measured, self.gait.stance_progress(), c.late_contact_phase, self._prev_contact,
            self._prev_loaded, self._yaw, vx, vy, wz, dt, self._p_des, pos, c.max_pos_error, self._yaw_des,
            c.max_yaw_error, self._feet_rel, feet_w, self._swing_start, self._swing_active, c.disturbance_tau,
            c.disturbance_max, est.vel, self._prev_vel, self._have_prev_vel, self._applied_accel, self.accel_bias,
            loaded, v_des)
        self._have_prev_vel = c.disturbance_tau > 0.0

        # footholds and MPC, at the MPC rate and at every contact change
        self._ticks_since_mpc += 1
        if self._force_mpc or self._ticks_since_mpc >= c.mpc_every_ticks or contact_event:
            self._update_footholds(est, v_des, wz, ~contact)
            self._run_mpc(est, feet_w, contact, loaded, v_des, wz)
            self._ticks_since_mpc = 0
            self._force_mpc = False

        # leg torques: stance -J^T R^T f, swing Cartesian PD + feed-forward, both plus leg gravity, the
        # swing damping's joint-space diagonal on the motor boards (one compiled call, control/kernels.py)
        tau, kd, dq_cmd = np.empty(12), np.empty(12), np.empty(12)
        leg_torques(state.q, state.dq, R, pos, vel, est.omega_body, legs.foot_pos, legs.foot_vel, legs.jac, contact,
                    loaded, feet_w, self._targets, self._swing_start, self.gait.swing_progress(), self.gait.swing_time,
                    c.step_height, c.touchdown_speed, self.forces, self.swing_kp, self.swing_kd, c.swing_joint_damping,
                    c.joint_damping_comp, c.joint_friction_comp, go2.TORQUE_LIMITS, c.stance_kd, GRAVITY, self.mass,
                    *self._leg_consts, tau, kd, dq_cmd, self._swing_force, self.swing_error, self.swing_effort,
                    self._applied_accel)
        self.tau = tau
        self._check_leg_contact(state, (~contact).tolist(), measured.tolist())  # swing legs (a late foot is not)
        z = self._zeros12
        return LowCmd(q=z, dq=dq_cmd, kp=z, kd=kd, tau=tau)  # dq_cmd: the boards' target, else zeros

    def _check_leg_contact(self, state: LowState, swing: list[bool], measured: list[bool]) -> None:
        """A swing leg that needs far more horizontal force than its free swing does is pushing against
        something (a wall, a chair leg): flag it and back off, away from where the leg was blocked."""
        c = self.cfg
        if not c.leg_contact_detect:
            self.leg_contact[:] = False
            return
        lo, hi = c.leg_contact_phase[0], c.leg_contact_phase[1]
        force = c.leg_contact_force
        over = [sw and lo < s < hi and not m and e > force for sw, s, m, e in
                zip(swing, self.gait.swing_progress().tolist(), measured, self.swing_effort.tolist())]
        self._leg_count = [n + 1 if o else 0 for n, o in zip(self._leg_count, over)]
        hit_l = [n >= c.leg_contact_ticks for n in self._leg_count]
        was = self.leg_contact.tolist()
        if hit_l == was:  # nothing new (the common case): keep the flags
            return
        hit = np.array(hit_l)
        new = hit & ~self.leg_contact
        self.leg_contact = hit
        if new.any():
            self.leg_contacts += int(new.sum())
            push = self._swing_force[new].sum(axis=0)  # the leg was pulled toward the obstacle
            n = float(np.hypot(push[0], push[1]))
            if n > 1e-6:
                self._backoff_v = -push / n * c.leg_contact_backoff_speed
                self._backoff_until = state.time + c.leg_contact_backoff_s

    @property
    def backing_off(self) -> bool:
        """Backing away from where a leg touched something (``leg_contact_backoff_s`` after the touch)."""
        return self._t_now < self._backoff_until

    def _update_footholds(self, est: BaseEstimate, v_des: np.ndarray, wz: float, swinging: np.ndarray) -> None:
        """Raibert footholds (world) for the swing legs: hip at touchdown + T_st/2 v + k (v - v_des) + h/g v x w."""
        if not swinging.any():
            return
        c = self.cfg
        pos, vel = est.pos, est.vel
        t_rem = (1.0 - self.gait.swing_progress()) * self.gait.swing_time
        t_st = self.gait.stance_time
        yaw_td = self._yaw + wz * t_rem
        cy, sy = np.cos(yaw_td), np.sin(yaw_td)
        nx, ny = NOMINAL_FOOT_XY[:, 0], NOMINAL_FOOT_XY[:, 1]
        hip_x = pos[0] + v_des[0] * t_rem + cy * nx - sy * ny
        hip_y = pos[1] + v_des[1] * t_rem + sy * nx + cy * ny
        c0, s0 = math.cos(self._yaw), math.sin(self._yaw)
        r_x, r_y = c0 * nx - s0 * ny, s0 * nx + c0 * ny  # hip offsets now, world
        w_z = float((est.R @ est.omega_body)[2])
        v_hip_x, v_hip_y = vel[0] - w_z * r_y, vel[1] + w_z * r_x  # v + w x r
        vd_x, vd_y = v_des[0] - wz * r_y, v_des[1] + wz * r_x
        hg = c.body_height / GRAVITY
        off_x = 0.5 * t_st * vd_x + c.raibert_k * (v_hip_x - vd_x) + hg * v_des[1] * wz
        off_y = 0.5 * t_st * vd_y + c.raibert_k * (v_hip_y - vd_y) - hg * v_des[0] * wz
        n = np.hypot(off_x, off_y)
        scale = np.minimum(1.0, c.max_foothold_offset / np.maximum(n, 1e-9))
        self._targets[swinging, 0] = (hip_x + off_x * scale)[swinging]
        self._targets[swinging, 1] = (hip_y + off_y * scale)[swinging]
        self._targets[swinging, 2] = self.ground_z - c.touchdown_depth

    def _run_mpc(self, est: BaseEstimate, feet_w: np.ndarray, contact_now: np.ndarray, loaded: np.ndarray,
                 v_des: np.ndarray, wz: float) -> None:
        t0, c0 = time.perf_counter(), time.thread_time()
        c = self.cfg
        N, h = c.mpc_horizon, c.mpc_dt
        sched = self.gait.schedule(N, h)  # (N, 4), row k: step acting from t + k h
        x0, x_ref, r = np.empty(12), np.empty((N, 12)), np.empty((N, 4, 3))
        vx, vy, _ = self.command_smooth.tolist()
        kernels.mpc_references(est.rpy, self._yaw, est.pos, est.vel, est.R @ est.omega_body, self._yaw_des,
                               self._p_des, vx, vy, wz, h, c.body_height, self.orientation_offset, self.com_b,
                               self.ground_z, self.gait.stance_time, NOMINAL_FOOT_XY, feet_w, self._targets, sched,
                               contact_now, loaded, x0, x_ref, r)
        sol = self.mpc.solve(x0, x_ref, r, sched, mu=self.slip.mu_feet, accel_bias=self.accel_bias,
                             shift=self._ticks_since_mpc >= self.cfg.mpc_every_ticks // 2)
        self.forces = sol.first.copy()
        self.mpc_status = sol.status
        self.mpc_ms.append((time.perf_counter() - t0) * 1e3)
        self.mpc_cpu_ms.append((time.thread_time() - c0) * 1e3)
