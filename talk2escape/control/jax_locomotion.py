"""The trot controller of :mod:`talk2escape.control.locomotion` as pure JAX functions, for batched rollouts.

Same structure as :class:`~talk2escape.control.locomotion.LocomotionController` in ``balance`` mode
(gait schedule with the stand/trot switch, command ramp, integrated position/yaw references,
disturbance observer, Raibert footholds, minimum-jerk swing under Cartesian PD, stance forces from
the convex MPC over the single rigid body with the friction pyramid, replanning at the MPC rate and at
every contact change, leg gravity and joint-friction feed-forward, torque limits) plus the ``fallen``
mode (joint damping once roll or pitch exceed ``fall_angle``). Not here: ``passive``/``stand_up``
(the batched rollouts start standing) and the Kalman filter: the state comes from the simulator
(ground truth, as the CPU controller's ``GroundTruthEstimator``); foot contacts are thresholded
normal forces, as the Go2's foot sensors are.

Everything is a function of arrays: :class:`LocoParams` (the tunable numbers, a batch of parameter
sets is a LocoParams of stacked arrays), :class:`LocoState` (the controller's memory) and
:class:`Observation` (what it reads each 500 Hz tick). A tick is split in three so that a batch can
skip the MPC when no robot needs it (under ``vmap`` a per-robot ``cond`` would run it every tick):
:func:`tick_pre_mpc` (per robot), :func:`tick_mpc` (per robot, the expensive part) and
:func:`tick_post_mpc` (per robot); :func:`batched_tick` wires them for a batch.

Leg kinematics and leg gravity are written out analytically (the three-joint Go2 leg); the composite
inertia of the MPC's rigid body is the CPU controller's, from Pinocchio, computed once on the host.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from talk2escape.config import LocomotionConfig
from talk2escape.control.gait import NOMINAL_FOOT_XY
from talk2escape.control.jax_mpc import MpcProblem, MpcWeights, solve_mpc
from talk2escape.robot import go2

GRAVITY = 9.81
TICK = 0.002
TROT_OFFSETS = np.array([0.0, 0.5, 0.5, 0.0])
TROT_DUTY = 0.5


# ---- data -----------------------------------------------------------------------------------------
class LocoParams(NamedTuple):
    """The tunable numbers (LocomotionConfig's names); each a jnp array, batched with a leading axis."""

    q_weights: jax.Array
    r_weight: jax.Array
    terminal_weight: jax.Array
    mu: jax.Array
    fz_max: jax.Array
    mpc_dt: jax.Array
    mpc_every_ticks: jax.Array
    inertia_scale: jax.Array
    disturbance_tau: jax.Array
    disturbance_max: jax.Array
    body_height: jax.Array
    max_pos_error: jax.Array
    max_yaw_error: jax.Array
    lin_accel_limit: jax.Array
    yaw_accel_limit: jax.Array
    gait_period: jax.Array
    step_height: jax.Array
    raibert_k: jax.Array
    max_foothold_offset: jax.Array
    swing_kp: jax.Array
    swing_kd: jax.Array
    stance_kd: jax.Array
    joint_damping_comp: jax.Array
    joint_friction_comp: jax.Array
    touchdown_depth: jax.Array
    touchdown_speed: jax.Array
    late_contact_phase: jax.Array
    fall_angle: jax.Array


TUNABLE_FIELDS = LocoParams._fields


def params_from_config(cfg: LocomotionConfig, dtype=jnp.float32) -> LocoParams:
    """One parameter set (no batch axis) from the locomotion section."""
    vals = {}
    for name in TUNABLE_FIELDS:
        v = getattr(cfg, name)
        vals[name] = jnp.asarray(v, jnp.int32 if name == "mpc_every_ticks" else dtype)
    return LocoParams(**vals)


def stack_params(params: list[LocoParams]) -> LocoParams:
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *params)


class RobotConstants(NamedTuple):
    """Host-computed constants of the robot model (not tuned)."""

    mass: jax.Array  # () whole robot with payload
    com_b: jax.Array  # (3,) CoM in the base frame at the stand pose
    inertia_body: jax.Array  # (3, 3) locked-joint composite inertia about the CoM


def robot_constants(cfg: LocomotionConfig, dtype=jnp.float32) -> RobotConstants:
    """The CPU controller's rigid body (Pinocchio's composite inertia at the stand pose)."""
    from talk2escape.control.kinematics import LegKinematics

    mass, com, inertia = LegKinematics(cfg.payload_mass).composite_inertia(go2.STAND_Q)
    return RobotConstants(jnp.asarray(mass, dtype), jnp.asarray(com, dtype), jnp.asarray(inertia, dtype))


class Observation(NamedTuple):
    q: jax.Array  # (12,) Unitree order
    dq: jax.Array  # (12,)
    pos: jax.Array  # (3,) base, world
    quat: jax.Array  # (4,) w x y z, world <- base
    vel: jax.Array  # (3,) base linear velocity, world
    omega_body: jax.Array  # (3,)
    foot_contact: jax.Array  # (4,) bool


class LocoState(NamedTuple):
    yaw: jax.Array  # unwrapped
    yaw_raw: jax.Array
    yaw_des: jax.Array
    p_des: jax.Array  # (3,)
    cmd_smooth: jax.Array  # (3,)
    trot: jax.Array  # bool: current gait is trot
    phase: jax.Array
    pending_stand: jax.Array  # bool
    gait_prev_contact: jax.Array  # (4,) bool (the scheduler's own)
    prev_contact: jax.Array  # (4,) bool
    prev_loaded: jax.Array  # (4,) bool
    swing_start: jax.Array  # (4, 3)
    swing_active: jax.Array  # (4,) bool
    targets: jax.Array  # (4, 3)
    ticks_since_mpc: jax.Array  # int
    force_mpc: jax.Array  # bool
    accel_bias: jax.Array  # (3,)
    prev_vel: jax.Array  # (3,)
    have_prev_vel: jax.Array  # bool
    applied_accel: jax.Array  # (3,)
    forces: jax.Array  # (4, 3) last MPC forces, world
    qp_x: jax.Array  # (12 N,) last QP solution (warm start)
    qp_y: jax.Array  # (20 N,)
    has_qp: jax.Array  # bool
    fallen: jax.Array  # bool
    mpc_solves: jax.Array  # int, count


# ---- geometry -------------------------------------------------------------------------------------
def quat_to_R(q: jax.Array) -> jax.Array:
    q = q / jnp.linalg.norm(q)
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rpy_from_R(R: jax.Array) -> jax.Array:
    roll = jnp.arctan2(R[2, 1], R[2, 2])
    pitch = -jnp.arcsin(jnp.clip(R[2, 0], -1.0, 1.0))
    yaw = jnp.arctan2(R[1, 0], R[0, 0])
    return jnp.stack([roll, pitch, yaw])


def _wrap(a):
    return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def _rx(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# per leg (Unitree order): hip origin, thigh side, and the link CoMs in their joint frames
_HIP, _SIDE = go2.LEG_HIP_ORIGINS, go2.LEG_SIDES
_COM_HIP, _COM_THIGH, _COM_CALF = go2.LEG_COM_HIP, go2.LEG_COM_THIGH, go2.LEG_COM_CALF


def _leg_frames(q3, leg: int):
    """Joint frames of one leg (base frame): (R_hip, p_hip), (R_thigh, p_thigh), (R_calf, p_calf)."""
    R0 = _rx(q3[0])
    p0 = jnp.asarray(_HIP[leg])
    R1 = R0 @ _ry(q3[1])
    p1 = p0 + R0 @ jnp.array([0.0, _SIDE[leg] * go2.THIGH_OFFSET, 0.0])
    R2 = R1 @ _ry(q3[2])
    p2 = p1 + R1 @ jnp.array([0.0, 0.0, -go2.THIGH_LENGTH])
    return (R0, p0), (R1, p1), (R2, p2)


def _foot(q3, leg: int):
    _, _, (R2, p2) = _leg_frames(q3, leg)
    return p2 + R2 @ jnp.array([go2.FOOT_OFFSET_X, 0.0, -go2.CALF_LENGTH])


def leg_kinematics(q: jax.Array, dq: jax.Array):
    """Foot positions (4, 3), velocities J dq (4, 3) and Jacobians (4, 3, 3), base frame, Unitree order."""
    q4, dq4 = q.reshape(4, 3), dq.reshape(4, 3)
    pos, jac = [], []
    for leg in range(4):
        pos.append(_foot(q4[leg], leg))
        jac.append(jax.jacfwd(lambda x, leg=leg: _foot(x, leg))(q4[leg]))
    pos, jac = jnp.stack(pos), jnp.stack(jac)
    return pos, jnp.einsum("lij,lj->li", jac, dq4), jac


def leg_gravity(q: jax.Array, gravity_base: jax.Array) -> jax.Array:
    """Joint torques (12,) that hold each leg's own weight (gravity given in the base frame)."""
    q4 = q.reshape(4, 3)

    def potential(q3, leg):
        (R0, p0), (R1, p1), (R2, p2) = _leg_frames(q3, leg)
        c0 = p0 + R0 @ jnp.asarray(_COM_HIP[leg])
        c1 = p1 + R1 @ jnp.asarray(_COM_THIGH[leg])
        c2 = p2 + R2 @ jnp.asarray(_COM_CALF[leg])
        return -(go2.HIP_MASS * c0 + go2.THIGH_MASS * c1 + go2.CALF_MASS * c2) @ gravity_base

    return jnp.concatenate([jax.grad(lambda x, leg=leg: potential(x, leg))(q4[leg]) for leg in range(4)])


# ---- gait -----------------------------------------------------------------------------------------
def _leg_phases(phase):
    return (phase + jnp.asarray(TROT_OFFSETS)) % 1.0


def _gait_views(trot, phase):
    """contact, stance progress, swing progress of the current gait (GaitScheduler's views)."""
    lp = _leg_phases(phase)
    c = lp < TROT_DUTY
    contact = jnp.where(trot, c, True)
    stance_s = jnp.where(trot, jnp.where(c, lp / TROT_DUTY, 0.0), 1.0)
    swing_s = jnp.where(trot, jnp.where(c, 0.0, (lp - TROT_DUTY) / (1.0 - TROT_DUTY)), 0.0)
    return contact, stance_s, swing_s


# ---- the tick -------------------------------------------------------------------------------------
def initial_state(p: LocoParams, obs: Observation, horizon: int) -> LocoState:
    """The state right after entering ``balance`` standing (what LocomotionController._enter does)."""
    R = quat_to_R(obs.quat)
    yaw = rpy_from_R(R)[2]
    f = obs.pos.dtype
    z3, z4 = jnp.zeros(3, f), jnp.zeros((4, 3), f)
    ones4 = jnp.ones(4, bool)
    return LocoState(
        yaw=yaw, yaw_raw=yaw, yaw_des=yaw, p_des=obs.pos, cmd_smooth=z3,
        trot=jnp.asarray(False), phase=jnp.asarray(0.0, f), pending_stand=jnp.asarray(False),
        gait_prev_contact=ones4, prev_contact=ones4, prev_loaded=ones4,
        swing_start=z4, swing_active=jnp.zeros(4, bool), targets=z4,
        ticks_since_mpc=jnp.asarray(10 ** 6, jnp.int32), force_mpc=jnp.asarray(True),
        accel_bias=z3, prev_vel=z3, have_prev_vel=jnp.asarray(False), applied_accel=z3, forces=z4,
        qp_x=jnp.zeros(12 * horizon, f), qp_y=jnp.zeros(20 * horizon, f), has_qp=jnp.asarray(False),
        fallen=jnp.asarray(False), mpc_solves=jnp.asarray(0, jnp.int32),
    )


class TickContext(NamedTuple):
    """What the post-MPC half of a tick needs from the first half."""

    R: jax.Array
    feet_w: jax.Array
    foot_pos: jax.Array
    foot_vel: jax.Array
    jac: jax.Array
    contact: jax.Array
    loaded: jax.Array
    swing_s: jax.Array
    fallen_now: jax.Array


def tick_pre_mpc(p: LocoParams, k: RobotConstants, s: LocoState, obs: Observation, cmd: jax.Array,
                 horizon: int, dt: float = TICK):
    """First half of a tick: gait, references, observer, footholds, the MPC inputs and whether to solve."""
    foot_pos, foot_vel, jac = leg_kinematics(obs.q, obs.dq)
    R = quat_to_R(obs.quat)
    rpy = rpy_from_R(R)
    yaw_u = s.yaw + _wrap(rpy[2] - s.yaw_raw)
    fallen = s.fallen | (jnp.maximum(jnp.abs(rpy[0]), jnp.abs(rpy[1])) > p.fall_angle)
    vel, pos = obs.vel, obs.pos
    # command ramp
    lim = jnp.stack([p.lin_accel_limit, p.lin_accel_limit, p.yaw_accel_limit]) * dt
    cs = s.cmd_smooth + jnp.clip(cmd - s.cmd_smooth, -lim, lim)
    vx, vy, wz = cs[0], cs[1], cs[2]
    # gait selection (auto) and the scheduler's set_gait / advance
    moving_cmd = (jnp.maximum(jnp.abs(cmd[0]), jnp.abs(cmd[1])) > 0.02) | (jnp.abs(cmd[2]) > 0.05)
    still = (jnp.max(jnp.abs(cs)) < 0.02) & (jnp.hypot(vel[0], vel[1]) < 0.15)
    want_trot = moving_cmd | ~still
    start_trot = want_trot & ~s.trot
    trot = s.trot | start_trot
    pending = jnp.where(start_trot, False, s.pending_stand | (~want_trot & s.trot))
    phase = jnp.where(start_trot, TROT_DUTY % 1.0, s.phase)
    phase = jnp.where(trot, (phase + dt / p.gait_period) % 1.0, phase)
    c_adv = _leg_phases(phase) < TROT_DUTY
    td_gait = c_adv & ~s.gait_prev_contact
    to_stand = trot & pending & jnp.any(td_gait)
    gait_prev = jnp.where(trot & ~to_stand, c_adv, True)
    trot = trot & ~to_stand
    pending = pending & ~to_stand
    contact, stance_s, swing_s = _gait_views(trot, phase)
    swing_time = jnp.where(trot, (1.0 - TROT_DUTY) * p.gait_period, 0.0)
    stance_time = 0.5 * p.gait_period  # duty * period for the trot, half a period while standing
    loaded = contact & (obs.foot_contact | (stance_s > p.late_contact_phase))
    liftoff = s.prev_contact & ~contact
    touchdown = contact & ~s.prev_contact
    # integrated references
    cy, sy = jnp.cos(yaw_u), jnp.sin(yaw_u)
    v_des = jnp.stack([cy * vx - sy * vy, sy * vx + cy * vy, 0.0])
    pd_xy = s.p_des[:2] + v_des[:2] * dt
    e = pd_xy - pos[:2]
    n = jnp.linalg.norm(e)
    scale = jnp.where(n > p.max_pos_error, p.max_pos_error / jnp.maximum(n, 1e-12), 1.0)
    pd_xy = pos[:2] + e * scale
    p_des = s.p_des.at[:2].set(pd_xy)
    yaw_des = s.yaw_des + wz * dt
    yaw_des = yaw_u + jnp.clip(yaw_des - yaw_u, -p.max_yaw_error, p.max_yaw_error)
    feet_w = pos + foot_pos @ R.T
    swinging = ~contact
    new_swing = liftoff | (swinging & ~s.swing_active)
    swing_start = jnp.where(new_swing[:, None], feet_w, s.swing_start)
    swing_active = (s.swing_active | new_swing) & swinging
    # disturbance observer
    use_dob = p.disturbance_tau > 0.0
    alpha = dt / jnp.where(use_dob, p.disturbance_tau, 1.0)
    ab = s.accel_bias + alpha * ((vel - s.prev_vel) / dt - s.applied_accel - s.accel_bias)
    ab = jnp.clip(ab, -p.disturbance_max, p.disturbance_max)
    accel_bias = jnp.where(use_dob & s.have_prev_vel, ab, s.accel_bias)
    prev_vel = jnp.where(use_dob, vel, s.prev_vel)
    have_prev_vel = s.have_prev_vel | use_dob
    # replanning
    ticks = s.ticks_since_mpc + 1
    new_load = loaded & ~s.prev_loaded
    need = s.force_mpc | (ticks >= p.mpc_every_ticks) | jnp.any(liftoff) | jnp.any(touchdown) | jnp.any(new_load)
    need = need & ~fallen
    # Raibert footholds for the swing legs (applied only on a replanning tick)
    t_rem = (1.0 - swing_s) * swing_time
    yaw_td = yaw_u + wz * t_rem
    cyt, syt = jnp.cos(yaw_td), jnp.sin(yaw_td)
    nom = jnp.asarray(NOMINAL_FOOT_XY, pos.dtype)
    nx, ny = nom[:, 0], nom[:, 1]
    hip_x = pos[0] + v_des[0] * t_rem + cyt * nx - syt * ny
    hip_y = pos[1] + v_des[1] * t_rem + syt * nx + cyt * ny
    r_x, r_y = cy * nx - sy * ny, sy * nx + cy * ny
    w_z = (R @ obs.omega_body)[2]
    v_hip_x, v_hip_y = vel[0] - w_z * r_y, vel[1] + w_z * r_x
    vd_x, vd_y = v_des[0] - wz * r_y, v_des[1] + wz * r_x
    hg = p.body_height / GRAVITY
    off_x = 0.5 * stance_time * vd_x + p.raibert_k * (v_hip_x - vd_x) + hg * v_des[1] * wz
    off_y = 0.5 * stance_time * vd_y + p.raibert_k * (v_hip_y - vd_y) - hg * v_des[0] * wz
    on = jnp.hypot(off_x, off_y)
    sc = jnp.minimum(1.0, p.max_foothold_offset / jnp.maximum(on, 1e-9))
    new_t = jnp.stack([hip_x + off_x * sc, hip_y + off_y * sc,
                       jnp.full_like(hip_x, go2.FOOT_RADIUS - p.touchdown_depth)], -1)
    targets = jnp.where((need & swinging)[:, None], new_t, s.targets)
    # the MPC problem (built on every tick, solved only when some robot of the batch needs it)
    N, h = horizon, p.mpc_dt
    kk = jnp.arange(N, dtype=pos.dtype)
    sched = jnp.where(trot, ((phase + kk[:, None] * h / p.gait_period + jnp.asarray(TROT_OFFSETS)) % 1.0) < TROT_DUTY,
                      True)
    x0 = jnp.concatenate([rpy[:2], yaw_u[None], pos, R @ obs.omega_body, vel])
    yaw_ref = yaw_des + wz * h * (kk + 1.0)
    yaw_steps = yaw_des + wz * h * kk
    vxw = jnp.cos(yaw_steps) * vx - jnp.sin(yaw_steps) * vy
    vyw = jnp.sin(yaw_steps) * vx + jnp.cos(yaw_steps) * vy
    zN = jnp.zeros(N, pos.dtype)
    x_ref = jnp.stack([zN, zN, yaw_ref, p_des[0] + jnp.cumsum(vxw) * h, p_des[1] + jnp.cumsum(vyw) * h,
                       zN + p.body_height, zN, zN, zN + wz,
                       jnp.concatenate([vxw[1:], vxw[-1:]]), jnp.concatenate([vyw[1:], vyw[-1:]]), zN], -1)
    px = pos[0] + jnp.concatenate([jnp.zeros(1, pos.dtype), jnp.cumsum(vxw[:-1]) * h])
    py = pos[1] + jnp.concatenate([jnp.zeros(1, pos.dtype), jnp.cumsum(vyw[:-1]) * h])
    pz = jnp.concatenate([pos[2:3], jnp.full((N - 1,), 1.0, pos.dtype) * p.body_height])
    yaw_k = jnp.concatenate([yaw_u[None], yaw_ref[:-1]])
    cyk, syk = jnp.cos(yaw_k), jnp.sin(yaw_k)
    com_w = jnp.stack([px + cyk * k.com_b[0] - syk * k.com_b[1], py + syk * k.com_b[0] + cyk * k.com_b[1],
                       pz + k.com_b[2]], -1)
    same_stance = jnp.cumprod(sched, axis=0).astype(bool) & contact[None, :]
    nomw = jnp.stack([px[:, None] + cyk[:, None] * nx - syk[:, None] * ny + 0.5 * stance_time * vxw[:, None],
                      py[:, None] + syk[:, None] * nx + cyk[:, None] * ny + 0.5 * stance_time * vyw[:, None],
                      jnp.full((N, 4), go2.FOOT_RADIUS, pos.dtype)], -1)
    feet = jnp.where(same_stance[:, :, None], feet_w[None], jnp.where(~contact[None, :, None], targets[None], nomw))
    r = feet - com_w[:, None, :]
    sched0 = sched.at[0].set(sched[0] & loaded)
    problem = MpcProblem(x0=x0, x_ref=x_ref, r_feet=r, contact=sched0, accel_bias=accel_bias,
                         shift=ticks >= p.mpc_every_ticks // 2)
    s_new = s._replace(
        yaw=yaw_u, yaw_raw=rpy[2], yaw_des=yaw_des, p_des=p_des, cmd_smooth=cs, trot=trot, phase=phase,
        pending_stand=pending, gait_prev_contact=gait_prev, prev_contact=contact, prev_loaded=loaded,
        swing_start=swing_start, swing_active=swing_active, targets=targets,
        ticks_since_mpc=jnp.where(need, 0, ticks), force_mpc=s.force_mpc & ~need,
        accel_bias=accel_bias, prev_vel=prev_vel, have_prev_vel=have_prev_vel)
    # a fallen robot's controller keeps its memory (its mode no longer runs the balance code)
    s_new = jax.tree_util.tree_map(lambda a, b: jnp.where(fallen, a, b), s._replace(fallen=fallen, yaw=yaw_u,
                                                                                     yaw_raw=rpy[2]),
                                   s_new._replace(fallen=fallen))
    ctx = TickContext(R=R, feet_w=feet_w, foot_pos=foot_pos, foot_vel=foot_vel, jac=jac, contact=contact,
                      loaded=loaded, swing_s=swing_s, fallen_now=fallen)
    return s_new, ctx, problem, need


def mpc_weights(p: LocoParams, k: RobotConstants) -> MpcWeights:
    return MpcWeights(mass=k.mass, inertia_body=k.inertia_body * p.inertia_scale, dt=p.mpc_dt, mu=p.mu,
                      fz_max=p.fz_max, q_weights=p.q_weights, r_weight=p.r_weight, terminal_weight=p.terminal_weight)


def tick_mpc(p: LocoParams, k: RobotConstants, s: LocoState, problem: MpcProblem, iterations: int, rho: float,
             dense_constraints: bool = False, kkt: str = "riccati"):
    """The convex MPC of one robot: (first forces (4, 3), QP solution, multipliers)."""
    forces, sol = solve_mpc(mpc_weights(p, k), problem, s.qp_x, s.qp_y, s.has_qp, iterations=iterations, rho=rho,
                            dense_constraints=dense_constraints, kkt=kkt)
    return forces[0], sol.x, sol.y


def tick_post_mpc(p: LocoParams, k: RobotConstants, s: LocoState, ctx: TickContext, obs: Observation,
                  mpc_out, need: jax.Array):
    """Second half of a tick: leg torques (12,) to apply through the motor law, and the new state."""
    f_new, qx, qy = mpc_out
    forces = jnp.where(need, f_new, s.forces)
    s = s._replace(forces=forces, qp_x=jnp.where(need, qx, s.qp_x), qp_y=jnp.where(need, qy, s.qp_y),
                   has_qp=s.has_qp | need, mpc_solves=s.mpc_solves + need.astype(jnp.int32))
    R, pos, vel = ctx.R, obs.pos, obs.vel
    tau = leg_gravity(obs.q, R[2] * -GRAVITY)
    stance = ctx.contact & ctx.loaded
    F = -(forces @ R)
    some_swing = jnp.any(~stance)
    targets = jnp.where((some_swing & stance)[:, None], ctx.feet_w, s.targets)
    late = ctx.contact & ~ctx.loaded
    t_sw = jnp.maximum(jnp.where(s.trot, (1.0 - TROT_DUTY) * p.gait_period, 0.0), 1e-6)
    # minimum-jerk swing (gait.swing_reference), all legs at once
    sw = jnp.clip(ctx.swing_s, 0.0, 1.0)
    b = sw ** 3 * (10.0 - 15.0 * sw + 6.0 * sw * sw)
    db = 30.0 * sw * sw * (1.0 - sw) ** 2 / t_sw
    st, tg = s.swing_start, targets
    apex = jnp.maximum(st[:, 2], tg[:, 2]) + p.step_height
    up = sw < 0.5
    u = jnp.where(up, 2.0 * sw, 2.0 * sw - 1.0)
    z0, z1 = jnp.where(up, st[:, 2], apex), jnp.where(up, apex, tg[:, 2])
    bz = u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u)
    dbz = 60.0 * u * u * (1.0 - u) ** 2 / t_sw
    p_sw = jnp.stack([st[:, 0] + (tg[:, 0] - st[:, 0]) * b, st[:, 1] + (tg[:, 1] - st[:, 1]) * b,
                      z0 + (z1 - z0) * bz], -1)
    v_sw = jnp.stack([(tg[:, 0] - st[:, 0]) * db, (tg[:, 1] - st[:, 1]) * db, (z1 - z0) * dbz], -1)
    p_late = jnp.stack([tg[:, 0], tg[:, 1], ctx.feet_w[:, 2]], -1)
    v_late = jnp.zeros_like(v_sw).at[:, 2].set(-p.touchdown_speed)
    pts = jnp.where(late[:, None], p_late, p_sw)
    vels = jnp.where(late[:, None], v_late, v_sw)
    w0, w1, w2 = obs.omega_body[0], obs.omega_body[1], obs.omega_body[2]
    Wt = jnp.array([[0.0, w2, -w1], [-w2, 0.0, w0], [w1, -w0, 0.0]])
    p_b = (pts - pos) @ R
    v_b = (vels - vel) @ R - p_b @ Wt
    F_sw = p.swing_kp * (p_b - ctx.foot_pos) + p.swing_kd * (v_b - ctx.foot_vel)
    F = jnp.where(stance[:, None], F, F_sw)
    tau = tau + jnp.einsum("lij,li->lj", ctx.jac, F).reshape(-1)
    dq = obs.dq
    tau = tau + p.joint_damping_comp * dq + p.joint_friction_comp * jnp.tanh(dq * 20.0)
    limits = jnp.asarray(go2.TORQUE_LIMITS, tau.dtype)
    tau = jnp.clip(tau, -limits, limits)
    f_sum = jnp.sum(jnp.where(stance[:, None], forces, 0.0), axis=0)
    applied = (f_sum / k.mass).at[2].add(-GRAVITY)
    kd = jnp.repeat(jnp.where(stance, p.stance_kd, 0.0), 3)
    motor = jnp.clip(tau - kd * dq, -limits, limits)  # the LowCmd through the motor driver's law
    damped = jnp.clip(-1.0 * dq, -limits, limits)  # fallen: LowCmd(kd=1)
    fallen = ctx.fallen_now
    s_bal = s._replace(targets=targets, applied_accel=applied)
    s_out = jax.tree_util.tree_map(lambda a, b: jnp.where(fallen, a, b), s, s_bal)
    return s_out, jnp.where(fallen, damped, motor)


def batched_tick(p: LocoParams, k: RobotConstants, s: LocoState, obs: Observation, cmd: jax.Array,
                 horizon: int, qp_iterations: int, qp_rho: float, dt: float = TICK, qp_kkt: str = "riccati"):
    """One tick for a batch (leading axis on p, s, obs, cmd): torques (B, 12) and the new states.

    The MPC runs for the whole batch when any robot needs it (``lax.cond`` on the batch), and each
    robot keeps the result only if it asked for it: its own replanning times are respected.
    """
    pre = jax.vmap(lambda pp, ss, oo, cc: tick_pre_mpc(pp, k, ss, oo, cc, horizon, dt))
    s, ctx, problem, need = pre(p, s, obs, cmd)

    def solve(_):
        return jax.vmap(lambda pp, ss, pb: tick_mpc(pp, k, ss, pb, qp_iterations, qp_rho, kkt=qp_kkt))(p, s, problem)

    def skip(_):
        return s.forces, s.qp_x, s.qp_y

    mpc_out = jax.lax.cond(jnp.any(need), solve, skip, None)
    post = jax.vmap(lambda pp, ss, cc, oo, mo, nn: tick_post_mpc(pp, k, ss, cc, oo, mo, nn))
    s, tau = post(p, s, ctx, obs, mpc_out, need)
    return s, tau
