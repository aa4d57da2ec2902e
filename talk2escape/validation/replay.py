"""Open-loop replay of a robot log in the simulator: the model's prediction of what the robot did.

The log is cut into short windows (``window_s``, 0.5 s by default); each window starts from the logged state
(joints, IMU attitude, the stance feet on the floor; the base's height and velocity, which no sensor gives, then
fitted to the window's first 50 ms: :meth:`Replay.refine_starts`) and steps the MuJoCo
model of the robot under the logged commands, one physics step per 500 Hz tick, through the same motor
torque law as the simulated Go2 (``sim/robot.py``: Unitree PD with the torque clip, zero-order hold, the
command delay line). Restarting every window keeps a replay from diverging, so the error is the model's
error over half a second, not an accumulated drift.

:class:`Replay` is set up once per log (model, windows, command indices) and then, like an OSQP problem,
updated and solved in the loop: :meth:`Replay.run` takes a parameter dict (``robot.*`` names) and returns
the simulated joint positions, velocities and foot forces at every logged tick the windows cover. The windows
are simulations of one ``mujoco.batch.Batch`` (MuJoCo's thread pool of simulations, bit-identical to stepping each
alone), with a model per parameter point, so :meth:`Replay.run_many` runs a Jacobian's points x windows at once.
Which command a tick applied is read from the log itself (:func:`align_commands`: the motor boards report the
torque they command, and one logged command reproduces it), so jitter on the link does not become a model error,
and the command latency is measured from the same alignment (``ReplayConfig.align_commands``, what identification
uses). Without alignment (the simulator's own prediction) the latency is a continuous parameter (the commands of
neighbouring ticks blended linearly), so that a least-squares fit can move it smoothly; at whole ticks it equals the
simulated Go2's delay line.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import mujoco
import numpy as np

from talk2escape.config import FaultConfig, RobotConfig, RunConfig, per_motor
from talk2escape.robot import go2
from talk2escape.sim.go2_model import with_point_mass
from talk2escape.sim.payload import SERVO_ACTUATOR, SERVO_JOINT
from talk2escape.sim.robot import CONTACT_THRESHOLD, CONTROL_PERIOD, motor_torques
from talk2escape.sim.scene import build_scene
from talk2escape.validation.log import LogError, RobotLog

# the replay's parameters: robot.* keys the model takes without a rebuild
REPLAY_PARAMS = ("motor_strength", "joint_damping", "joint_armature", "joint_frictionloss", "payload_mass_kg",
                 "payload_com_offset_m", "command_latency_s", "foot_friction", "actuator_lag_s")
LAG_PRIME_TICKS = 8  # ticks of the logged torque law a window's lagged torque is settled over before it starts
MAX_SIMS = 1024  # windows stepped together on one batch (a Jacobian's points x windows run in chunks of this many)


@dataclass(frozen=True)
class ReplayConfig:
    window_s: float = 0.5  # s per window; each restarts from the logged state
    max_gap_s: float = 0.003  # s between two logged states beyond which a window ends (a lost state)
    # residual scales: about a well-fitted model's error per tick (so the three kinds weigh alike)
    sigma_q: float = 0.005  # rad
    sigma_dq: float = 0.1  # rad/s
    sigma_force: float = 5.0  # N of foot force
    use_force: bool = True  # foot forces carry the trunk's load (payload); off for a hung robot
    # project out of each window's residual what an error in its inferred start (the base's height and velocity)
    # would explain: those are not measured, and the fit must not bend the robot's parameters to absorb them
    project_start: bool = True
    # apply at each tick the command the motor boards report they applied (align_commands) instead of the newest
    # one delayed by the model's constant latency: what identification replays (command_latency_s is then measured,
    # not fitted); off, the replay is the simulator's own prediction (validation, held-out errors)
    align_commands: bool = False
    # refine each window's inferred start (base height and velocity) by fitting the window's first ticks: the
    # stance-foot inference is off by about half a millimetre in height and a few mm/s, and MuJoCo's stiff contact
    # turns half a millimetre into newtons of foot force for the whole window (0 = keep the inference)
    refine_start_s: float = 0.05
    refine_start_iterations: int = 4
    # replay every n-th window only (a coarse first pass of a fit: a third of the data finds the neighbourhood)
    window_stride: int = 1


@dataclass
class Windows:
    """Index ranges into the log's states: window w replays states start[w] .. start[w] + n[w]."""

    start: np.ndarray
    n: np.ndarray
    covered: np.ndarray = field(default=None)  # indices of the states a replay predicts (not the starts)

    def __post_init__(self):
        if self.covered is None:
            self.covered = np.concatenate([np.arange(s + 1, s + n + 1) for s, n in zip(self.start, self.n)]) \
                if len(self.start) else np.zeros(0, int)


def make_windows(log: RobotLog, window_s: float = 0.5, max_gap_s: float = 0.003, t_from: float | None = None,
                 t_to: float | None = None) -> Windows:
    """Windows of ``window_s`` over the log (optionally only inside ``[t_from, t_to)`` s of log time), none
    across a gap between two logged states."""
    n_win = max(2, int(round(window_s / CONTROL_PERIOD)))
    t = log.t
    gaps = np.flatnonzero(np.diff(t) > max_gap_s)
    edges = np.r_[0, gaps + 1, len(t)]  # runs of consecutive states
    starts, lengths = [], []
    lo = -np.inf if t_from is None else t_from
    hi = np.inf if t_to is None else t_to
    for a, b in zip(edges[:-1], edges[1:]):
        s = a
        while s + n_win < b:
            if lo <= t[s] and t[s + n_win] < hi:
                starts.append(s)
                lengths.append(n_win)
            s += n_win
    return Windows(np.array(starts, int), np.array(lengths, int))


def command_index(log: RobotLog) -> np.ndarray:
    """For each logged state k, the index of the command in effect from it to the next state: the newest
    command sent before the next tick (the controller answers state k within its tick)."""
    idx = np.searchsorted(log.cmd_t, log.t + 0.999 * CONTROL_PERIOD, side="right") - 1
    return np.clip(idx, 0, len(log.cmd_t) - 1)


@dataclass(frozen=True)
class CommandAlignment:
    """Which logged command each tick applied, read from the motor boards' own torque reports.

    ``applied[k]``: the command in effect from state k to state k + 1. ``delay_ticks``: the ticks between a
    command answering a state and the tick it takes effect, the most common over the ticks that tell (ticks where
    neighbouring commands differ); ``matched_share``: the ticks whose reported torque one candidate reproduces."""

    applied: np.ndarray
    delay_ticks: int
    delay_share: float  # of the telling ticks, those at ``delay_ticks``
    matched_share: float
    telling_ticks: int


MAX_DELAY_TICKS = 22  # 44 ms: past the identification space's latency bound (40 ms)
# A command's stamp is the deploy side's clock, the newest state's tick plus the wall time since it arrived, so it
# can read later than the tick the robot applied it at: a state reaches the controller some time after its tick,
# and a lockstep simulator stands still while a slow controller computes. Over DDS on loopback (nominal robot,
# lockstep bridge) 39 % of the ticks applied the command stamped one tick later, 10 % two ticks later, and a few
# up to ten ticks later, the longest a lockstep bridge waits (the identification bench's 20 ms).
MAX_LEAD_TICKS = 10


def align_commands(log: RobotLog, max_delay_ticks: int = MAX_DELAY_TICKS,
                   max_lead_ticks: int = MAX_LEAD_TICKS) -> CommandAlignment:
    """The command each tick applied, from the LowStates' ``tau_est``.

    A motor board reports the torque it commands: ``tau_est[k + 1] = clip(kp (q* - q[k]) + kd (dq* - dq[k]) + tau)``
    of the LowCmd it applied over the step from state k (the PD law acts on the joint state at the step's start). So
    every candidate command (the one answering state k, up to ``max_delay_ticks`` earlier ones and ``max_lead_ticks``
    later ones, see :data:`MAX_LEAD_TICKS`) predicts a torque, and the one that reproduces the report is the one
    the robot applied. A constant latency is the usual answer; but
    a command that crossed the link late, or two that arrived within one tick, shift single ticks, and a replay that
    assumes a constant latency applies the wrong command there (a model error the fit would absorb into the
    robot's parameters). Where candidates tie (identical commands), the common delay is taken."""
    ci = command_index(log)
    n, m = len(log.t), len(log.cmd_t)
    lim = np.asarray(go2.TORQUE_LIMITS, float)
    delays = np.arange(-max_lead_ticks, max_delay_ticks + 1)  # negative: stamped after the tick it took effect
    err = np.empty((max(n - 1, 0), len(delays)))
    for a, dl in enumerate(delays):
        j = np.clip(ci[:-1] - dl, 0, m - 1)
        pred = log.cmd_kp[j] * (log.cmd_q[j] - log.q[:-1]) + log.cmd_kd[j] * (log.cmd_dq[j] - log.dq[:-1]) + log.cmd_tau[j]
        err[:, a] = np.abs(np.clip(pred, -lim, lim) - log.tau_est[1:]).max(axis=1)
    if not len(err):
        return CommandAlignment(ci.copy(), 0, 0.0, 0.0, 0)
    best = err.min(axis=1)
    # the reports' own resolution: float32 on the wire here, a current sensor's noise on a robot
    tol = 1e-3 + 2.0 * float(np.median(best))
    close = err <= best[:, None] + tol
    telling = close.sum(axis=1) == 1
    picked = delays[np.argmin(err, axis=1)]
    if telling.any():
        counts = np.bincount(picked[telling] + max_lead_ticks, minlength=len(delays))
        common = int(np.argmax(counts)) - max_lead_ticks
        share = float(counts[common + max_lead_ticks] / telling.sum())
    else:
        common, share = 0, 0.0
    # ties: the common delay where it is among the best, else the best candidate nearest to it
    dist = np.where(close, np.abs(delays[None, :] - common), np.iinfo(np.int64).max)
    chosen = delays[np.argmin(dist, axis=1)]
    applied = np.empty(n, int)
    applied[:-1] = np.clip(ci[:-1] - chosen, 0, m - 1)
    applied[-1] = np.clip(ci[-1] - common, 0, m - 1)
    matched = float(np.mean(best <= tol + 1e-3))
    return CommandAlignment(applied, common, round(share, 4), round(matched, 4), int(telling.sum()))


def gyro_bias_from_still(log: RobotLog, seconds: float = 1.5, skip_s: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """The gyroscope's bias from the log's still stand (its first ``seconds``, or the ``stand`` segment, less its
    first ``skip_s``): (mean, standard error).

    A robot standing on a PD hold is still to the eye but not quite: its feet creep on the floor by a few mrad/s
    of trunk rotation. So the bias is the gyro's mean less the rate at which the IMU's own attitude turned over the
    segment (its quaternion at the end against the start). The attitude must not come from the gyro alone for
    this to hold (true of the simulated IMU; on a robot whose yaw is the integrated gyro, the yaw bias cancels and
    reads as zero)."""
    end = log.t[0] + seconds
    for seg in log.meta.get("segments", []):
        if seg.get("name") == "stand":
            end = log.t[0] + float(seg["t1"])
            break
    still = np.flatnonzero((log.t >= log.t[0] + skip_s) & (log.t < end))
    if len(still) < 10:
        raise LogError("the log has no still stand to read the gyroscope's bias from (under 10 states)")
    g = log.imu_gyro[still]
    q0, q1 = log.imu_quat[still[0]], log.imu_quat[still[-1]]
    dq = np.zeros(4)
    mujoco.mju_mulQuat(dq, _conjugate(q0 / np.linalg.norm(q0)), q1 / np.linalg.norm(q1))  # body-frame rotation
    turned = np.zeros(3)
    mujoco.mju_quat2Vel(turned, dq, float(log.t[still[-1]] - log.t[still[0]]))
    # neighbouring samples are correlated (the trunk's small sway): the standard error uses blocks of 50
    blocks = g[: len(g) // 50 * 50].reshape(-1, 50, 3).mean(axis=1) if len(g) >= 100 else g
    se = blocks.std(axis=0, ddof=1) / np.sqrt(len(blocks))
    return g.mean(axis=0) - turned, se


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


class Replay:
    """A log's windows replayed on the model of ``cfg`` with parameter overrides (set up once, run often)."""

    def __init__(self, log: RobotLog, cfg: RunConfig | None = None, windows: Windows | None = None,
                 config: ReplayConfig = ReplayConfig(), gyro_bias: np.ndarray | None = None,
                 start_params: dict | None = None, threads: int = 1):
        """``start_params``: the parameters under which the windows' start states are refined and their
        sensitivities taken (default: the configuration's robot, the model the replay predicts with); ``threads``:
        the batch's threads stepping the windows."""
        base = cfg or RunConfig()
        self.hanging = bool(log.meta.get("hanging", base.sim.hang))
        # what run() uses for a parameter it is not given: the configuration's robot
        self.defaults = {k: getattr(base.robot, k) for k in REPLAY_PARAMS}
        # the replay's own model: an empty floor (or the test stand), no faults, the nominal robot (the
        # parameters are written into copies of this model per call, absolutely: _write_params)
        nominal = RobotConfig()
        self.cfg = base.model_copy(update={
            "robot": base.robot.model_copy(update={k: getattr(nominal, k) for k in REPLAY_PARAMS}),
            "world": base.world.model_copy(update={"name": "empty"}),
            "sim": base.sim.model_copy(update={"hang": self.hanging}),
            "faults": FaultConfig(),
        })
        self.config = config
        self.log = log
        self.windows = windows or make_windows(log, config.window_s, config.max_gap_s)
        if config.window_stride > 1:
            self.windows = Windows(self.windows.start[::config.window_stride], self.windows.n[::config.window_stride])
        if not len(self.windows.start):
            raise LogError(f"the log ({log.duration_s:.1f} s) holds no complete {config.window_s} s window")
        scene = build_scene(self.cfg, world=None)
        self.model = scene.model
        m = self.model
        if abs(m.opt.timestep - CONTROL_PERIOD) > 1e-12:
            raise ValueError(f"sim.timestep: the replay steps once per 500 Hz tick ({CONTROL_PERIOD} s), got "
                             f"{m.opt.timestep}")
        self.data = mujoco.MjData(m)
        self.threads = threads
        self._models: list[mujoco.MjModel] = []  # one per parameter point of a call (_point_models)
        self._sims = None  # the mujoco.batch.Batch the windows run on (_batch)
        self._command_sets: dict = {}  # the commands each tick applies, by latency (_commands)
        jids = [m.joint(n).id for n in go2.JOINT_NAMES]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jids])
        self._act = np.array([m.actuator(n).id for n in go2.MOTOR_NAMES])
        self._touch = np.array([m.sensor_adr[m.sensor(f"{leg}_touch").id] for leg in go2.UNITREE_LEGS])
        self._imu_quat = slice(int(m.sensor_adr[m.sensor("imu_quat").id]), int(m.sensor_adr[m.sensor("imu_quat").id]) + 4)
        self._imu_gyro = slice(int(m.sensor_adr[m.sensor("imu_gyro").id]), int(m.sensor_adr[m.sensor("imu_gyro").id]) + 3)
        self._feet = np.array([m.geom(leg).id for leg in go2.UNITREE_LEGS])
        self._base = m.body("base").id
        self._servo_act = m.actuator(SERVO_ACTUATOR).id
        self._servo_qadr = m.jnt_qposadr[m.joint(SERVO_JOINT).id]
        self._servo_vadr = m.jnt_dofadr[m.joint(SERVO_JOINT).id]
        # the payload servo's logged angle at every state (a plan that swept it), else None: it holds still
        self._servo_at = (np.interp(log.t, log.servo_t, log.servo_angle) if len(log.servo_t) > 1 else None)
        self._limits = np.asarray(go2.TORQUE_LIMITS, float)
        # the nominal values the overrides replace
        self._nominal = dict(gear=m.actuator_gear[self._act, 0].copy(), damping=m.dof_damping[self._vadr].copy(),
                             armature=m.dof_armature[self._vadr].copy(),
                             frictionloss=m.dof_frictionloss[self._vadr].copy(),
                             foot_friction=m.geom_friction[self._feet, 0].copy(),
                             mass=float(m.body_mass[self._base]), ipos=m.body_ipos[self._base].copy(),
                             iquat=m.body_iquat[self._base].copy(), inertia=m.body_inertia[self._base].copy())
        self.alignment = align_commands(log) if config.align_commands else None
        self._cmd_of_state = self.alignment.applied if self.alignment is not None else command_index(log)
        self.gyro_bias = np.zeros(3) if gyro_bias is None else np.asarray(gyro_bias, float)
        self._foot_height = self._standing_foot_height()
        self._starts = [self._initial_state(int(s)) for s in self.windows.start]
        self._projection = None  # the start-state sensitivities, built at the first residual
        self.start_params = dict(self.defaults if start_params is None else {**self.defaults, **start_params})
        if config.refine_start_s > 0 and not self.hanging:
            self.refine_starts(self.start_params)

    # ---- set up once ---------------------------------------------------------------------------------
    def _standing_foot_height(self) -> tuple[float, float, float]:
        """How the stance feet rest on the floor: their centre height and normal force when the nominal robot
        stands still on four feet, and how much lower a foot sits per newton more (MuJoCo's soft contact
        yields in proportion to load), measured by standing once more with 5 kg on the trunk."""
        m, d = self.model, self.data
        hold = np.asarray(go2.STAND_Q, float)
        z = np.zeros(12)
        kp, kd = np.full(12, 40.0), np.full(12, 1.0)
        rests = []
        mass = float(m.body_mass[self._base])
        for extra in (0.0, 5.0):
            m.body_mass[self._base] = mass + extra
            mujoco.mj_resetDataKeyframe(m, d, m.key("stand").id)
            for _ in range(750):
                motor_torques(hold, z, kp, kd, z, d.qpos, d.qvel, self._qadr, self._vadr, self._act, self._limits,
                              d.ctrl)
                mujoco.mj_step(m, d)
            rests.append((float(d.geom_xpos[self._feet, 2].mean()), float(d.sensordata[self._touch].mean())))
        m.body_mass[self._base] = mass
        (z0, f0), (z1, f1) = rests
        return z0, f0, (z0 - z1) / max(f1 - f0, 1e-6)

    def _initial_state(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """qpos and qvel of logged state ``k``: joints as logged, attitude and rate from the IMU, the base's height
        and velocity from the stance feet (resting on the floor, sunk by their load, not moving); with no foot
        down, the deploy side's estimated velocity."""
        m, d, log = self.model, self.data, self.log
        mujoco.mj_resetDataKeyframe(m, d, m.key("stand").id)
        qpos = d.qpos.copy()
        qvel = np.zeros(m.nv)
        qpos[self._qadr] = log.q[k]
        qvel[self._vadr] = log.dq[k]
        if self._servo_at is not None:  # the servo where the log has it, turning as it did
            qpos[self._servo_qadr] = self._servo_at[k]
            qvel[self._servo_vadr] = (self._servo_at[min(k + 1, len(log.t) - 1)] - self._servo_at[max(k - 1, 0)]) / (
                2.0 * CONTROL_PERIOD)
        # the simulated Go2's sensors are evaluated before the physics step integrates (MuJoCo's order), so a
        # state's IMU and foot forces describe the tick before its joints: state k's are in state k + 1
        s = min(k + 1, len(log.t) - 1)
        quat = np.asarray(log.imu_quat[s], float)
        qpos[3:7] = quat / np.linalg.norm(quat)
        qvel[3:6] = log.imu_gyro[s] - self.gyro_bias
        if self.hanging:
            return qpos, qvel
        qpos[0:3] = 0.0
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        rest_z, rest_force, sink_per_n = self._foot_height
        feet_z = d.geom_xpos[self._feet, 2]
        force = log.foot_force[s]
        stance = force > CONTACT_THRESHOLD
        if not stance.any():
            v = log.base_vel[k]
            qvel[0:3] = v if np.all(np.isfinite(v)) else 0.0
            qpos[2] = rest_z - feet_z.min()
            return qpos, qvel
        # a foot's centre sits lower the more it carries (the soft contact's penetration, linear about rest)
        target = rest_z - sink_per_n * (force[stance] - rest_force)
        qpos[2] = float(np.mean(target - feet_z[stance]))
        # stance feet roll without slipping: a foot's contact point is still, so its centre moves at
        # omega x (0, 0, r); the base's velocity is what makes that so with the base's linear velocity at zero
        vel = np.zeros(6)
        v_feet = []
        up = np.array([0.0, 0.0, go2.FOOT_RADIUS])
        for g in self._feet[stance]:
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, int(g), vel, 0)
            v_feet.append(vel[3:] - np.cross(vel[:3], up))
        qvel[0:3] = -np.mean(v_feet, axis=0)
        return qpos, qvel

    def refine_starts(self, params: dict) -> None:
        """Fit each window's unmeasured start state (base height, base velocity) to its first
        ``refine_start_s`` of joint positions, velocities and foot forces under ``params``: damped Gauss-Newton
        on finite differences, a step kept only when it lowers the window's error. Parameters act on a
        50 ms stretch far less than the start state does, which is what lets the two be told apart. Every window
        is refined at once, each on its own (a window whose three step lengths all fail stops there)."""
        ticks = max(2, int(round(self.config.refine_start_s / CONTROL_PERIOD)))
        n = np.minimum(ticks, self.windows.n)
        qpos = np.array([s[0] for s in self._starts])
        qvel = np.array([s[1] for s in self._starts])
        r = self._head_residuals(params, qpos, qvel, np.arange(len(n)), n)
        live = np.arange(len(n))
        steps = self._START_STEPS
        for _ in range(self.config.refine_start_iterations):
            if not len(live):
                break
            moved = [self._moved_starts(qpos[live], qvel[live], [(j, step, which)]) for j, step, which in steps]
            cols = self._head_residuals(params, np.concatenate([m[0] for m in moved]),
                                        np.concatenate([m[1] for m in moved]), np.tile(live, len(steps)),
                                        np.tile(n[live], len(steps)))
            delta = {}
            for a, w in enumerate(live):
                J = np.stack([(cols[c * len(live) + a] - r[w]) / steps[c][1] for c in range(len(steps))], axis=1)
                delta[w] = -np.linalg.lstsq(J, r[w], rcond=None)[0]
            pending = live
            for shrink in (1.0, 0.5, 0.25):
                if not len(pending):
                    break
                qp, qv = qpos[pending].copy(), qvel[pending].copy()
                for a, w in enumerate(pending):
                    for (j, _, which), dx in zip(steps, shrink * delta[w]):
                        (qp if which == "qpos" else qv)[a, j] += dx
                r_new = self._head_residuals(params, qp, qv, pending, n[pending])
                better = np.array([rn @ rn < r[w] @ r[w] for rn, w in zip(r_new, pending)], bool)
                for a in np.flatnonzero(better):
                    w = pending[a]
                    qpos[w], qvel[w], r[w] = qp[a], qv[a], r_new[a]
                pending = pending[~better]
            live = np.setdiff1d(live, pending)  # no step length helped: this window is done
        self._starts = list(zip(qpos, qvel))
        self.start_params = {**self.defaults, **params}
        self._projection = None

    @staticmethod
    def _moved_starts(qpos: np.ndarray, qvel: np.ndarray, moves) -> tuple[np.ndarray, np.ndarray]:
        qp, qv = qpos.copy(), qvel.copy()
        for j, step, which in moves:
            (qp if which == "qpos" else qv)[:, j] += step
        return qp, qv

    def _head_residuals(self, params: dict, qpos0: np.ndarray, qvel0: np.ndarray, windows: np.ndarray,
                        n: np.ndarray) -> list[np.ndarray]:
        """The scaled errors (joint positions, velocities, foot forces, tick by tick) of the first ``n[i]`` ticks of
        window ``windows[i]`` from the start ``(qpos0[i], qvel0[i])``, one flat array per start."""
        c, log = self.config, self.log
        first = self.windows.start[windows]
        rec = self._simulate([params], np.zeros(len(first), int), qpos0, qvel0, first, n)
        out = []
        for i, (s, k) in enumerate(zip(first, n)):
            nxt = np.arange(s + 1, s + k + 1)
            out.append(np.concatenate([(rec["q"][i, :k] - log.q[nxt]) / c.sigma_q,
                                       (rec["dq"][i, :k] - log.dq[nxt]) / c.sigma_dq,
                                       (rec["foot_force"][i, :k] - log.foot_force[nxt]) / c.sigma_force],
                                      axis=1).ravel())
        return out

    # ---- update ----------------------------------------------------------------------------------------
    def _write_params(self, m: mujoco.MjModel, params: dict) -> tuple[float, float]:
        """Write ``robot.*`` values (absent keys: the configuration's own) into ``m``, a copy of the replay's
        model; returns what is not a model field: the command latency (s) and the lag's share per physics step."""
        nom = self._nominal
        unknown = set(params) - set(REPLAY_PARAMS)
        if unknown:
            raise KeyError(f"replay parameters: unknown {sorted(unknown)} (known: {', '.join(REPLAY_PARAMS)})")
        params = {**self.defaults, **params}
        m.actuator_gear[self._act, 0] = nom["gear"] * np.asarray(per_motor(_scalar_or_list(params["motor_strength"])))
        m.dof_damping[self._vadr] = _per_joint(params.get("joint_damping"), nom["damping"])
        m.dof_armature[self._vadr] = _per_joint(params.get("joint_armature"), nom["armature"])
        m.dof_frictionloss[self._vadr] = _per_joint(params.get("joint_frictionloss"), nom["frictionloss"])
        # the feet outrank the floor (geom priority), so their coefficient is the contact's: it sets how stiffly a
        # stance foot holds sideways (the elliptic cone's regularisation scales with it), not only where it slips
        ff = params.get("foot_friction")
        m.geom_friction[self._feet, 0] = nom["foot_friction"] if ff is None else float(np.squeeze(ff))
        payload = float(np.squeeze(params.get("payload_mass_kg", 0.0)))
        b = self._base
        if payload > 1e-9:
            offset = np.asarray(params.get("payload_com_offset_m", np.zeros(3)), float)
            mass, inertial = with_point_mass(nom["mass"], dict(pos=nom["ipos"], quat=nom["iquat"], diag=nom["inertia"]),
                                             payload, offset)
            m.body_mass[b] = mass
            m.body_ipos[b], m.body_iquat[b], m.body_inertia[b] = inertial["pos"], inertial["quat"], inertial["diag"]
        else:
            m.body_mass[b], m.body_ipos[b] = nom["mass"], nom["ipos"]
            m.body_iquat[b], m.body_inertia[b] = nom["iquat"], nom["inertia"]
        mujoco.mj_setConst(m, self.data)
        lag = float(np.squeeze(params["actuator_lag_s"]))
        # the simulated Go2's lag (sim/robot.py): the applied torque moves this share of the way per physics step
        return float(np.squeeze(params["command_latency_s"])), (-np.expm1(-m.opt.timestep / lag) if lag > 0 else 0.0)

    def _point_models(self, points: list[dict]) -> tuple[list[mujoco.MjModel], np.ndarray, np.ndarray]:
        """A model per parameter point (copies of the replay's, kept between calls) with each point's command
        latency and lag share."""
        while len(self._models) < len(points):
            self._models.append(copy.copy(self.model))
        latency, alpha = np.zeros(len(points)), np.zeros(len(points))
        for i, (m, p) in enumerate(zip(self._models, points)):
            latency[i], alpha[i] = self._write_params(m, p)
        return self._models[:len(points)], latency, alpha

    def _lagged_starts(self, first: np.ndarray, cmds, gather, alpha: np.ndarray) -> np.ndarray:
        """The torque the motors apply just before each window starts under the actuator lag: the motor boards'
        torque law on the logged states and commands of the ticks before, run through the lag (its memory fades by
        ``1 - alpha`` per tick, so a few ticks settle it; the first window starts settled). (S, 12); ``gather(arr,
        k)`` reads each simulation's command set at its ticks ``k``."""
        log = self.log
        cq, cdq, ckp, ckd, ctau = cmds
        lo = np.maximum(first - LAG_PRIME_TICKS, 0)
        count = np.maximum(first, lo + 1) - lo
        applied = None
        for j in range(LAG_PRIME_TICKS):
            k = np.minimum(lo + j, len(log.t) - 1)
            board = np.minimum(np.maximum(gather(ckp, k) * (gather(cq, k) - log.q[k])
                                          + gather(ckd, k) * (gather(cdq, k) - log.dq[k]) + gather(ctau, k),
                                          -self._limits), self._limits)
            if applied is None:
                applied = board
                continue
            step = (j < count)[:, None]
            applied = np.where(step, applied + alpha * (board - applied), applied)
        return applied

    def _commands(self, latency_s: float) -> tuple[np.ndarray, ...]:
        """The command applied from each logged state to the next, ``latency_s`` late (blended between ticks); with
        aligned commands, the one the robot reports it applied (the latency is in the alignment)."""
        log = self.log
        d = 0.0 if self.alignment is not None else max(0.0, latency_s / CONTROL_PERIOD)
        whole, frac = int(np.floor(d)), d - np.floor(d)
        key = (whole, frac)
        if key in self._command_sets:
            return self._command_sets[key]
        k = np.arange(len(log.t))
        a = self._cmd_of_state[np.clip(k - whole, 0, None)]
        b = self._cmd_of_state[np.clip(k - whole - 1, 0, None)]
        out = []
        for arr in (log.cmd_q, log.cmd_dq, log.cmd_kp, log.cmd_kd, log.cmd_tau):
            out.append(arr[a] if frac == 0.0 else (1.0 - frac) * arr[a] + frac * arr[b])
        if len(self._command_sets) >= 4:
            self._command_sets.pop(next(iter(self._command_sets)))
        self._command_sets[key] = tuple(out)
        return self._command_sets[key]

    # ---- solve -----------------------------------------------------------------------------------------
    def _batch(self, nsim: int):
        """The batch the windows run on (``mujoco.batch``: many simulations of one model on ``threads`` threads,
        bit-identical to stepping each alone), grown as needed up to :data:`MAX_SIMS`."""
        from mujoco import batch

        if self._sims is None or self._sims.nsim < nsim:
            self._sims = batch.Batch(self.model, nsim, nthread=self.threads)
        return self._sims

    def _simulate(self, points: list[dict], sim_point: np.ndarray, qpos0: np.ndarray, qvel0: np.ndarray,
                  first: np.ndarray, n: np.ndarray) -> dict[str, np.ndarray]:
        """Simulation ``i`` starts at logged state ``first[i]`` from ``(qpos0[i], qvel0[i])`` and steps ``n[i]``
        ticks under ``points[sim_point[i]]`` and the logged commands; records ``(S, max n, ...)`` of ``q``, ``dq``,
        ``foot_force``, ``base_gyro``, ``base_quat`` (rows past a simulation's ``n`` mean nothing)."""
        models, latency, alpha = self._point_models(points)
        groups = {lat: self._commands(lat) for lat in np.unique(latency)}
        S, N = len(first), int(n.max()) if len(n) else 0
        rec = dict(q=np.empty((S, N, 12)), dq=np.empty((S, N, 12)), foot_force=np.empty((S, N, 4)),
                   base_gyro=np.empty((S, N, 3)), base_quat=np.empty((S, N, 4)))
        for lo in range(0, S, MAX_SIMS):
            part = slice(lo, min(S, lo + MAX_SIMS))
            pts = sim_point[part]
            lat = latency[pts]
            if len(groups) == 1:
                cmds = groups[lat[0]]
                gather = lambda arr, k: arr[k]  # noqa: E731 (one command set for every simulation)
            else:
                keys = list(groups)
                g = np.searchsorted(keys, lat)
                cmds = tuple(np.stack([groups[key][i] for key in keys]) for i in range(5))
                gather = lambda arr, k, g=g: arr[g, k]  # noqa: E731
            self._run_chunk(models, pts, alpha[pts], qpos0[part], qvel0[part], first[part], n[part], cmds, gather,
                            {key: v[part] for key, v in rec.items()})
        return rec

    def _run_chunk(self, models, pts, alpha, qpos0, qvel0, first, n, cmds, gather, out) -> None:
        S, N, T = len(first), out["q"].shape[1], len(self.log.t)
        b = self._batch(S)
        b.set_models([models[p] for p in pts] + [models[0]] * (b.nsim - S))
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        qpos, qvel, ctrl, sensors = (b.bind(name)[:S] for name in ("qpos", "qvel", "ctrl", "sensordata"))
        qpos[:] = qpos0
        qvel[:] = qvel0
        ctrl[:] = 0.0
        ctrl[:, self._servo_act] = qpos0[:, self._servo_qadr]  # the camera servo holds where it is
        cq, cdq, ckp, ckd, ctau = cmds
        qadr, vadr, act, lim = self._qadr, self._vadr, self._act, self._limits
        lagged = alpha > 0
        applied = self._lagged_starts(first, cmds, gather, alpha[:, None]) if lagged.any() else None
        alpha, lagged = alpha[:, None], lagged[:, None]
        all_sims = np.arange(S)
        for t in range(N):
            active = n > t
            ids = all_sims if active.all() else np.flatnonzero(active)
            k = np.minimum(first + t, T - 1)
            if self._servo_at is not None:  # the servo's position loop is far faster than a tick: aim at the next angle
                ctrl[:, self._servo_act] = self._servo_at[np.minimum(k + 1, T - 1)]
            # the motor boards' torque law (sim/robot.py's motor_torques), lagged where the motors lag
            board = np.minimum(np.maximum(gather(ctau, k) + gather(ckp, k) * (gather(cq, k) - qpos[:, qadr])
                                          + gather(ckd, k) * (gather(cdq, k) - qvel[:, vadr]), -lim), lim)
            if applied is not None:
                applied = np.where(lagged, applied + alpha * (board - applied), board)
                ctrl[:, act] = applied
            else:
                ctrl[:, act] = board
            b.step(ids)
            out["q"][:, t] = qpos[:, qadr]
            out["dq"][:, t] = qvel[:, vadr]
            out["foot_force"][:, t] = sensors[:, self._touch]
            out["base_gyro"][:, t] = sensors[:, self._imu_gyro]
            out["base_quat"][:, t] = sensors[:, self._imu_quat]

    @staticmethod
    def _rows(rec: dict[str, np.ndarray], sims: slice, n: np.ndarray) -> dict[str, np.ndarray]:
        """The records of ``sims``, each cut to its ``n`` ticks, one after the other."""
        mask = np.arange(rec["q"].shape[1])[None, :] < n[:, None]
        return {key: v[sims][mask] for key, v in rec.items()}

    def run(self, params: dict | None = None, windows: slice = slice(None)) -> dict[str, np.ndarray]:
        """Replay every window (or the ``windows`` slice of them) under ``params``; arrays at their covered states
        (``windows.covered``): ``q``, ``dq`` (N, 12), ``foot_force`` (N, 4), ``base_gyro`` (N, 3), ``base_quat``
        (N, 4). The slices of a split, concatenated in order, are the whole run."""
        return self.run_many([params or {}], windows)[0]

    def run_many(self, points: list[dict], windows: slice = slice(None)) -> list[dict[str, np.ndarray]]:
        """:meth:`run` at several parameter points, every window of every point on one batch."""
        return self._run_starts(points, [self._starts[windows]], windows)

    def _run_starts(self, points: list[dict], start_sets: list[list], windows: slice = slice(None)
                    ) -> list[dict[str, np.ndarray]]:
        """:meth:`run` for each point under each set of window starts (points x start sets, point-major)."""
        first, n = self.windows.start[windows], self.windows.n[windows]
        W, P, V = len(first), len(points), len(start_sets)
        qpos0 = np.concatenate([np.array([s[0] for s in starts]) for starts in start_sets])
        qvel0 = np.concatenate([np.array([s[1] for s in starts]) for starts in start_sets])
        rec = self._simulate(points, np.repeat(np.arange(P), V * W), np.tile(qpos0, (P, 1)), np.tile(qvel0, (P, 1)),
                             np.tile(first, P * V), np.tile(n, P * V))
        return [self._rows(rec, slice(i * W, (i + 1) * W), n) for i in range(P * V)]

    def measured(self) -> dict[str, np.ndarray]:
        """The log's own values at the covered states (what :meth:`run` predicts)."""
        c, log = self.windows.covered, self.log
        return dict(q=log.q[c], dq=log.dq[c], foot_force=log.foot_force[c], base_gyro=log.imu_gyro[c] - self.gyro_bias,
                    base_quat=log.imu_quat[c])

    def raw_residual(self, sim: dict[str, np.ndarray]) -> np.ndarray:
        """The scaled difference, flat: joint positions, velocities and (on the floor) foot forces."""
        meas, c = self.measured(), self.config
        parts = [((sim["q"] - meas["q"]) / c.sigma_q).ravel(), ((sim["dq"] - meas["dq"]) / c.sigma_dq).ravel()]
        if c.use_force and not self.hanging:
            parts.append(((sim["foot_force"] - meas["foot_force"]) / c.sigma_force).ravel())
        return np.concatenate(parts)

    def residual(self, sim: dict[str, np.ndarray]) -> np.ndarray:
        """:meth:`raw_residual`, less in each window what an error of its start state would explain (the
        part of the residual in the span of its start-state sensitivities, :meth:`_start_sensitivity`)."""
        r = self.raw_residual(sim)
        if not (self.config.project_start and not self.hanging):
            return r
        if self._projection is None:
            self._projection = self._start_sensitivity()
        for idx, S, P in self._projection:
            r[idx] -= S @ (P @ r[idx])
        return r

    # the start-state directions and their steps: base height (m), base velocity x, y, z (m/s)
    _START_STEPS = ((2, 0.001, "qpos"), (0, 0.005, "qvel"), (1, 0.005, "qvel"), (2, 0.005, "qvel"))

    def _start_sensitivity(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per window, the raw residual's derivative with respect to the inferred start state, at the
        start's parameters (set up once): (element indices, S, pinv(S))."""
        qpos = np.array([s[0] for s in self._starts])
        qvel = np.array([s[1] for s in self._starts])
        moved = [self._moved_starts(qpos, qvel, [move]) for move in self._START_STEPS]
        runs = self._run_starts([dict(self.start_params)], [self._starts] + [list(zip(*m)) for m in moved])
        base = self.raw_residual(runs[0])
        J = np.stack([(self.raw_residual(run) - base) / step for run, (_, step, _) in zip(runs[1:], self._START_STEPS)],
                     axis=1)
        widths = (12, 12, 4) if self.config.use_force else (12, 12)
        row_window = np.repeat(np.arange(len(self.windows.n)), self.windows.n)
        elem_window = np.concatenate([np.repeat(row_window, w) for w in widths])
        out = []
        for w in range(len(self.windows.n)):
            idx = np.flatnonzero(elem_window == w)
            S = J[idx]
            out.append((idx, S, np.linalg.pinv(S)))
        return out


def _scalar_or_list(value):
    v = np.asarray(value, float).ravel()
    return float(v[0]) if v.size == 1 else v.tolist()


def _per_joint(value, nominal: np.ndarray) -> np.ndarray:
    if value is None:
        return nominal
    v = np.asarray(value, float).ravel()
    return np.full(12, float(v[0])) if v.size == 1 else v


def open_loop_errors(replay: Replay, sim: dict[str, np.ndarray]) -> dict:
    """Open-loop agreement of a replay with its log: RMSE per joint of position and velocity, of the base's
    angular rate and attitude, and how often the feet's contact state (foot force over the threshold) agrees."""
    meas = replay.measured()
    err_q = sim["q"] - meas["q"]
    err_dq = sim["dq"] - meas["dq"]
    # attitude error: the angle of the relative rotation between simulated and logged trunk orientation
    dots = np.abs(np.sum(sim["base_quat"] * meas["base_quat"] / np.linalg.norm(meas["base_quat"], axis=1,
                                                                                keepdims=True), axis=1))
    att = 2.0 * np.arccos(np.clip(dots, -1.0, 1.0))
    contact_sim = sim["foot_force"] > CONTACT_THRESHOLD
    contact_log = meas["foot_force"] > CONTACT_THRESHOLD
    return {
        "windows": int(len(replay.windows.start)),
        "seconds": float(replay.windows.n.sum() * CONTROL_PERIOD),
        "joint_pos_rmse_rad": dict(zip(go2.JOINT_NAMES, np.sqrt((err_q ** 2).mean(axis=0)).round(5).tolist())),
        "joint_vel_rmse_rad_s": dict(zip(go2.JOINT_NAMES, np.sqrt((err_dq ** 2).mean(axis=0)).round(4).tolist())),
        "joint_pos_rmse_rad_all": float(np.sqrt((err_q ** 2).mean())),
        "joint_vel_rmse_rad_s_all": float(np.sqrt((err_dq ** 2).mean())),
        "base_rate_rmse_rad_s": float(np.sqrt(((sim["base_gyro"] - meas["base_gyro"]) ** 2).mean())),
        "attitude_rmse_rad": float(np.sqrt((att ** 2).mean())),
        "foot_force_rmse_n": float(np.sqrt(((sim["foot_force"] - meas["foot_force"]) ** 2).mean())),
        "contact_agreement": float((contact_sim == contact_log).mean()),
    }
