"""Excitation plans for identifying a Go2's physical parameters: joint targets as a pure function of time.

A plan is what ``t2e sysid collect`` drives over DDS at 500 Hz: at every LowState it sends
``plan.command(t - t_start)`` (a :class:`~talk2escape.robot.interface.LowCmd` with the Unitree PD law's
targets, gains and feed-forward) and logs both, so the run becomes a :class:`~talk2escape.validation.log.RobotLog`
for :func:`talk2escape.validation.identify.fit`. Nothing here reads the robot's state: the plan is
open loop on top of the motor boards' joint PD hold, exactly like the usual stand (``LowCmd.hold``).

:func:`plan_floor` (the robot standing on the floor; the one to run on the real robot):

1. ``stand``: hold the standing pose (the IMU sees a still robot: gyro bias; the legs' static sag).
2. For one leg at a time (FR, RL, FL, RR): ``shift`` the trunk 5 cm away from that leg, toward the middle
   of the other three feet (feet fixed, inverse kinematics), ``lift`` its foot 9 cm, ``sweep`` its three joints
   with multisines (interleaved frequencies per joint, 0.4-5 Hz, peak 0.09/0.14/0.14 rad for
   hip/thigh/calf, ramped in and out), ``lower`` it, ``unshift``. Three feet stand throughout; two legs are
   never lifted together, and the lifted foot keeps at least 3 cm above the floor.
3. ``sway``: all four feet down, the trunk swayed in height (+-2 cm), roll and pitch (+-0.05 rad) and x/y
   (+-1.5 cm) by multisines of 0.3-2 Hz (the legs carry the trunk and any payload: loads, strength), while the
   payload's servo sweeps the camera about its yaw axis (1.5 rad +- 1.1 rad, multisine of 0.2-0.7 Hz): the
   payload's moving mass and the servo's reaction torque load the trunk in ways the sway alone does not. The
   servo is driven over the payload's own link and its measured angle logged (``/lowlevel/servo``), so that
   the replay turns the simulated servo as the robot's turned.

What each part makes observable: the lifted leg's motion against its own (known) link weight and
inertia gives motor strength, the latency (phase), joint damping, dry friction and armature; the stance
legs' sag and the sway give the trunk's load (payload) once the strength is known; the still stand
gives the gyro bias. Feet never slip (small trunk motions); the feet's friction coefficient shows only in how
stiffly a stance foot holds sideways (the contact model's tangential compliance).

:func:`plan_hanging` (the robot hung up, feet free, e.g. on a stand): all twelve joints swept at once with
larger multisines; no balance involved.

:func:`plan_walk` (on the floor, about 3 x 2 m of free space): a velocity staircase under the project's MPC
locomotion, the one part of a plan that is closed loop (the walking controller reads the state): stand, then
forward 0.2 and 0.4 m/s, stop, back 0.2 m/s, left and right 0.15 m/s, yaw +-0.5 rad/s, stop (each step the same
length; the path returns near its start). It validates the model where the robot works (trotting: contact
switches, swing legs) and identifies what walking loads, but its half-second windows replay worse than the
standing plan's (a window that starts with a foot touching down infers its start state badly: measured on a
nominal log, half the windows misfit 100x more than the rest), so the default fit plan stands.

Safety bounds (checked by :func:`check_plan`): joint targets 0.1 rad inside the joint ranges, target speed
below 4 rad/s, no target jumps (kp times a tick's target step under 0.5 N m), one lifted leg at most, the
lifted foot 3 cm above the floor; the servo inside its range and below 4 rad/s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from talk2escape.robot import go2
from talk2escape.robot.interface import LowCmd

STAND_KP = 40.0  # N m/rad: the stance legs' PD hold (LowCmd.hold's default)
SWING_KP = 30.0  # N m/rad: the lifted leg's PD (softer: a larger, better-excited response)
KD = 1.0  # N m s/rad everywhere
LIFT_M = 0.09  # m of foot lift
SHIFT_M = 0.05  # m of trunk shift toward the support triangle's middle
SWEEP_PEAK = np.array([0.09, 0.14, 0.14])  # rad, hip / thigh / calf peak of the lifted-leg multisine
SWEEP_FREQS = (0.4, 0.7, 1.1, 1.6, 2.3, 3.1, 4.0, 5.0)  # Hz, dealt round-robin to the three joints
HANG_PEAK = np.array([0.1, 0.2, 0.2])  # rad, hanging multisine peak per joint
HANG_FREQS = (0.3, 0.5, 0.8, 1.2, 1.7, 2.3, 3.0, 3.8, 4.7, 5.7, 6.8, 8.0)
SWAY_PEAK = np.array([0.015, 0.015, 0.02, 0.05, 0.05])  # x, y, z (m), roll, pitch (rad)
SWAY_FREQS = (0.3, 0.45, 0.65, 0.9, 1.2, 1.6, 2.0)
RAMP_S = 0.4  # s of multisine ramp-in / ramp-out
SERVO_CENTRE = 1.5  # rad: the middle of the servo's sweep (its range is -0.35 to 3 pi / 2 + 0.35)
SERVO_PEAK = 1.1  # rad about the centre
SERVO_FREQS = (0.2, 0.45, 0.7)  # Hz
SERVO_RAMP_S = 1.0  # s out to the centre and back
MAX_SERVO_SPEED = 4.0  # rad/s (the servo's own limit: ServoConfig.max_speed, 5.5)
MIN_CLEARANCE_M = 0.03  # lifted foot above the standing feet's height
MAX_TARGET_SPEED = 4.0  # rad/s
MAX_TICK_TORQUE = 0.5  # N m: kp times the largest target step between two 500 Hz ticks (no jumps)
_LEG_ORDER = ("FR", "RL", "FL", "RR")


# ---- leg kinematics (base frame, one leg; Unitree conventions of robot/go2.py) ---------------------
def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def foot_position(leg: int, q3: np.ndarray) -> np.ndarray:
    """Foot sphere centre of leg ``leg`` (Unitree index) in the base frame at its joint angles ``q3``."""
    name = go2.UNITREE_LEGS[leg]
    side = 1.0 if name.endswith("L") else -1.0
    calf = _ry(q3[2]) @ np.array([go2.FOOT_OFFSET_X, 0.0, -go2.CALF_LENGTH])
    thigh = np.array([0.0, 0.0, -go2.THIGH_LENGTH]) + calf
    return np.asarray(go2.HIP_OFFSETS[name]) + _rx(q3[0]) @ (np.array([0.0, side * go2.THIGH_OFFSET, 0.0])
                                                            + _ry(q3[1]) @ thigh)


def leg_ik(leg: int, target: np.ndarray, q0: np.ndarray, iters: int = 30) -> np.ndarray:
    """Joint angles (3,) that put leg ``leg``'s foot at ``target`` (base frame); damped least squares from ``q0``."""
    q = np.asarray(q0, float).copy()
    for _ in range(iters):
        err = target - foot_position(leg, q)
        if np.linalg.norm(err) < 1e-7:
            break
        J = np.empty((3, 3))
        for k in range(3):
            dq = np.zeros(3)
            dq[k] = 1e-6
            J[:, k] = (foot_position(leg, q + dq) - foot_position(leg, q - dq)) / 2e-6
        q += np.linalg.solve(J.T @ J + 1e-8 * np.eye(3), J.T @ err)
    return q


def _stance_ik(feet_world: np.ndarray, base_pos: np.ndarray, rpy: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """All twelve joint angles with the feet at ``feet_world`` (4, 3) and the base at ``base_pos``, ``rpy``."""
    R = _rz(rpy[2]) @ _ry(rpy[1]) @ _rx(rpy[0])
    q = np.asarray(q0, float).copy()
    for leg in range(4):
        q[3 * leg:3 * leg + 3] = leg_ik(leg, R.T @ (feet_world[leg] - base_pos), q0[3 * leg:3 * leg + 3])
    return q


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ---- signals ---------------------------------------------------------------------------------------
def _smooth(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 0 -> 1 on u in [0, 1] (clipped)."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


@dataclass(frozen=True)
class Multisine:
    """Sum of sines with Schroeder phases, scaled to a peak, ramped in and out over ``ramp`` s."""

    freqs: tuple[float, ...]
    peak: float
    duration: float
    ramp: float = RAMP_S
    phase0: float = 0.0
    _scale: float = field(default=1.0, compare=False)

    @classmethod
    def make(cls, freqs, peak: float, duration: float, phase0: float = 0.0) -> "Multisine":
        raw = cls(tuple(freqs), peak, duration, phase0=phase0)
        t = np.linspace(0.0, max(duration, 1e-3), 4000)
        m = float(np.max(np.abs(raw._raw(t)))) or 1.0
        return cls(tuple(freqs), peak, duration, phase0=phase0, _scale=peak / m)

    def _raw(self, t: np.ndarray) -> np.ndarray:
        n = len(self.freqs)
        out = np.zeros_like(t, dtype=float)
        for k, f in enumerate(self.freqs):
            phase = self.phase0 - math.pi * k * (k + 1) / n  # Schroeder: a low crest factor
            out += np.sin(2.0 * math.pi * f * t + phase) / (1.0 + f / 2.0)  # less amplitude up high
        return out

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, float)
        ramp = min(self.ramp, self.duration / 3.0)
        env = _smooth(t / ramp) * _smooth((self.duration - t) / ramp) if ramp > 0 else np.ones_like(t)
        return self._scale * env * self._raw(t)


# ---- plans -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Delayed:
    """A signal that starts ``delay`` s late (zero before)."""

    signal: Multisine
    delay: float

    def __call__(self, t):
        return self.signal(np.maximum(np.asarray(t, float) - self.delay, 0.0))


@dataclass(frozen=True)
class Segment:
    """One part of a plan: [t0, t1) s, what it does, and which leg is off the ground (None: all four stand)."""

    name: str
    t0: float
    t1: float
    kind: str  # stand | shift | lift | sweep | lower | unshift | sway | hang | walk
    lifted: str | None = None

    def as_dict(self) -> dict:
        return dict(name=self.name, t0=self.t0, t1=self.t1, kind=self.kind, lifted=self.lifted)


@dataclass(frozen=True)
class ExcitationPlan:
    """Joint targets, gains and feed-forward per 500 Hz tick as a pure function of the time since the start."""

    name: str
    segments: tuple[Segment, ...]
    _poses: dict  # segment name -> (q_from (12,), q_to (12,)) joint targets blended across the segment
    _signals: dict  # segment name -> (joint indices, [Multisine]) or ("sway", matrix (12, 5), [Multisine] x 5)
    _kp: dict  # segment name -> (12,) kp
    hanging: bool = False
    _velocity: dict = field(default_factory=dict)  # walk segment name -> (vx, vy, wz) for the locomotion controller
    _servo: dict = field(default_factory=dict)  # segment name -> (centre rad, Multisine): the payload servo's sweep

    @property
    def duration_s(self) -> float:
        return self.segments[-1].t1

    @property
    def walks(self) -> bool:
        """Whether some segment is walked by the locomotion controller (closed loop) rather than joint targets."""
        return any(s.kind == "walk" for s in self.segments)

    def velocity(self, t: float) -> tuple[float, float, float] | None:
        """The walking controller's velocity command at ``t`` (None outside walk segments)."""
        seg = self.segment_at(float(min(max(t, 0.0), self.duration_s)))
        return self._velocity.get(seg.name) if seg.kind == "walk" else None

    @property
    def sweeps_servo(self) -> bool:
        """Whether some segment sweeps the payload's servo (driven over the payload link, not the LowCmd)."""
        return bool(self._servo)

    def servo_angle(self, t: float) -> float:
        """The payload servo's goal at ``t`` (rad, 0 = facing forward): its sweep inside a sweeping segment, else
        forward."""
        t = float(min(max(t, 0.0), self.duration_s))
        seg = self.segment_at(t)
        sweep = self._servo.get(seg.name)
        return 0.0 if sweep is None else float(_servo_goal(sweep, t - seg.t0, seg.t1 - seg.t0))

    def segment_at(self, t: float) -> Segment:
        for seg in self.segments:
            if t < seg.t1:
                return seg
        return self.segments[-1]

    def q_target(self, t: float) -> np.ndarray:
        """(12,) joint targets at ``t`` s (held at the end pose after the plan)."""
        t = float(min(max(t, 0.0), self.duration_s))
        seg = self.segment_at(t)
        q_from, q_to = self._poses[seg.name]
        tau = t - seg.t0
        u = float(_smooth(np.array(tau / max(seg.t1 - seg.t0, 1e-9))))
        q = q_from + u * (q_to - q_from)
        sig = self._signals.get(seg.name)
        if sig is not None:
            if isinstance(sig[0], str):
                q = q + sig[1] @ np.array([float(s(tau)) for s in sig[2]])
            else:
                idx, sines = sig
                q = q.copy()
                q[idx] += np.array([float(s(tau)) for s in sines])
        return q

    def q_targets(self, ts: np.ndarray) -> np.ndarray:
        """(T, 12) joint targets at the times ``ts`` (:meth:`q_target` for many times at once)."""
        ts = np.clip(np.asarray(ts, float), 0.0, self.duration_s)
        out = np.empty((len(ts), 12))
        which = self.segment_indices(ts)
        for i, seg in enumerate(self.segments):
            mask = which == i
            if not mask.any():
                continue
            q_from, q_to = self._poses[seg.name]
            tau = ts[mask] - seg.t0
            u = _smooth(tau / max(seg.t1 - seg.t0, 1e-9))
            q = q_from[None, :] + u[:, None] * (q_to - q_from)[None, :]
            sig = self._signals.get(seg.name)
            if sig is not None:
                if isinstance(sig[0], str):
                    q = q + (sig[1] @ np.stack([s(tau) for s in sig[2]])).T
                else:
                    idx, sines = sig
                    q[:, idx] += np.stack([s(tau) for s in sines], axis=1)
            out[mask] = q
        return out

    def segment_indices(self, ts: np.ndarray) -> np.ndarray:
        """Index into ``segments`` of :meth:`segment_at` for each time of ``ts``."""
        ends = np.array([s.t1 for s in self.segments])
        return np.minimum(np.searchsorted(ends, np.asarray(ts, float), side="right"), len(self.segments) - 1)

    def command(self, t: float) -> LowCmd:
        """The LowCmd to send ``t`` s after the plan started (Unitree PD law: tau = kp (q - q_meas) + kd (dq - dq_meas));
        in a walk segment the stand hold (``run_plan`` asks the locomotion controller instead)."""
        h = 1e-4
        q = self.q_target(t)
        dq = (self.q_target(t + h) - self.q_target(t - h)) / (2.0 * h) if 0.0 < t < self.duration_s else np.zeros(12)
        seg = self.segment_at(float(min(max(t, 0.0), self.duration_s)))
        return LowCmd(q=q, dq=dq, kp=self._kp[seg.name].copy(), kd=np.full(12, KD), tau=np.zeros(12))

    def meta(self) -> dict:
        """What a log's ``meta`` records about the plan (name, segments, gains)."""
        return dict(plan=self.name, hanging=self.hanging, duration_s=self.duration_s,
                    segments=[s.as_dict() for s in self.segments], servo_sweeps=sorted(self._servo))


def _sweep_signals(leg: int, duration: float, freqs, peaks, phase0: float) -> tuple[np.ndarray, list]:
    idx = np.arange(3 * leg, 3 * leg + 3)
    sines = [Multisine.make(freqs[j::3], float(peaks[j]), duration, phase0=phase0 + 0.7 * j) for j in range(3)]
    return idx, sines


def plan_floor(seconds: float = 60.0, legs: tuple[str, ...] = _LEG_ORDER, amplitude: float = 1.0,
               servo_sweep: bool = True) -> ExcitationPlan:
    """The standing excitation (module doc), ``seconds`` long (at least 6 s per lifted leg plus 6 s).

    ``legs``: which legs to lift, one after the other (Unitree names); ``amplitude`` scales every sweep and sway
    (at most 1: the documented amplitudes are the safe ones); ``servo_sweep``: sweep the payload's servo during
    the sway (a robot without the servo payload: False)."""
    if not 0.0 < amplitude <= 1.0:
        raise ValueError(f"plan_floor: amplitude {amplitude} outside (0, 1]")
    if not legs or any(leg not in go2.UNITREE_LEGS for leg in legs):
        raise ValueError(f"plan_floor: legs {legs!r} must be Unitree leg names ({go2.UNITREE_LEGS})")
    fixed_per_leg = 1.0 + 0.8 + 0.8 + 1.0  # shift, lift, lower, unshift
    stand = 1.5
    spare = seconds - stand - len(legs) * fixed_per_leg
    if spare < 3.0 * len(legs) + 1.5:
        raise ValueError(f"plan_floor: {seconds} s is too short for {len(legs)} lifted legs "
                         f"(at least {stand + len(legs) * (fixed_per_leg + 3.0) + 1.5:.1f} s)")
    sway = max(1.5, 0.25 * spare)
    sweep = (spare - sway) / len(legs)
    q_stand = go2.STAND_Q.copy()
    feet0 = np.array([foot_position(i, q_stand[3 * i:3 * i + 3]) for i in range(4)])  # base frame = world at start
    base0 = np.zeros(3)
    segs, poses, signals, kps = [], {}, {}, {}
    kp_stand = np.full(12, STAND_KP)
    t = 0.0

    def add(name, dur, kind, q_from, q_to, lifted=None, kp=kp_stand, signal=None):
        nonlocal t
        segs.append(Segment(name, round(t, 6), round(t + dur, 6), kind, lifted))
        poses[name] = (np.asarray(q_from, float), np.asarray(q_to, float))
        kps[name] = np.asarray(kp, float)
        if signal is not None:
            signals[name] = signal
        t += dur

    add("stand", stand, "stand", q_stand, q_stand)
    for k, leg_name in enumerate(legs):
        leg = go2.UNITREE_LEGS.index(leg_name)
        # shift the trunk away from the lifted foot, perpendicular to the diagonal of its two neighbours
        others = [i for i in range(4) if i != leg]
        opposite = next(i for i in others if go2.UNITREE_LEGS[i][0] != leg_name[0] and go2.UNITREE_LEGS[i][1] != leg_name[1])
        nbrs = [i for i in others if i != opposite]
        diag = feet0[nbrs[1], :2] - feet0[nbrs[0], :2]
        diag /= np.linalg.norm(diag)
        away = feet0[opposite, :2] - feet0[leg, :2]
        perp = away - diag * (away @ diag)
        shift = np.zeros(3)
        shift[:2] = SHIFT_M * perp / np.linalg.norm(perp)
        q_shift = _stance_ik(feet0, base0 + shift, np.zeros(3), q_stand)
        lifted_target = feet0[leg] - shift + np.array([0.0, 0.0, LIFT_M])
        q_lift = q_shift.copy()
        q_lift[3 * leg:3 * leg + 3] = leg_ik(leg, lifted_target, q_shift[3 * leg:3 * leg + 3])
        kp_lift = kp_stand.copy()
        kp_lift[3 * leg:3 * leg + 3] = SWING_KP
        add(f"shift_{leg_name}", 1.0, "shift", q_stand, q_shift)
        add(f"lift_{leg_name}", 0.8, "lift", q_shift, q_lift, leg_name, kp_lift)
        add(f"sweep_{leg_name}", sweep, "sweep", q_lift, q_lift, leg_name, kp_lift,
            _sweep_signals(leg, sweep, SWEEP_FREQS, amplitude * SWEEP_PEAK, phase0=1.3 * k))
        add(f"lower_{leg_name}", 0.8, "lower", q_lift, q_shift, leg_name, kp_lift)
        add(f"unshift_{leg_name}", 1.0, "unshift", q_shift, q_stand)
    # sway: joint offsets linear in the trunk pose offset (x, y, z, roll, pitch), feet fixed
    M = np.zeros((12, 5))
    for j in range(5):
        d = np.zeros(5)
        d[j] = 1e-4
        qp = _stance_ik(feet0, base0 + np.r_[d[:3]], np.r_[d[3:], 0.0], q_stand)
        qm = _stance_ik(feet0, base0 - np.r_[d[:3]], -np.r_[d[3:], 0.0], q_stand)
        M[:, j] = (qp - qm) / 2e-4
    sines = [Multisine.make(SWAY_FREQS[j % 2::2] if j < 2 else SWAY_FREQS[(j - 2) % 3::3],
                            amplitude * float(SWAY_PEAK[j]), sway, phase0=0.9 * j) for j in range(5)]
    add("sway", sway, "sway", q_stand, q_stand, signal=("sway", M, sines))
    servo = {"sway": _servo_sweep(sway, amplitude)} if servo_sweep else {}
    return ExcitationPlan("floor", tuple(segs), poses, signals, kps, _servo=servo)


def _servo_sweep(duration: float, amplitude: float) -> tuple[float, "_Delayed"]:
    """The servo's sweep over a segment of ``duration`` s: out to the middle of its range and back over
    ``SERVO_RAMP_S`` (or a third of a short segment), a multisine about the middle in between (ramped in and out
    over as long); both scaled down together where a short segment would turn the servo faster than
    ``0.9 MAX_SERVO_SPEED``."""
    ramp = min(SERVO_RAMP_S, duration / 3.0)
    inner = max(0.1, duration - 2.0 * ramp)
    ts = np.arange(0.0, duration, 0.002)
    scale = 1.0
    for _ in range(3):
        sine = dataclasses.replace(Multisine.make(SERVO_FREQS, scale * amplitude * SERVO_PEAK, inner, phase0=0.4),
                                   ramp=min(ramp, inner / 3.0))
        sweep = (scale * SERVO_CENTRE, _Delayed(sine, ramp))
        speed = float(np.max(np.abs(np.diff(_servo_goal(sweep, ts, duration))))) / 0.002
        if speed <= 0.9 * MAX_SERVO_SPEED:
            break
        scale *= 0.9 * MAX_SERVO_SPEED / speed
    return sweep


def _servo_goal(sweep: tuple[float, "_Delayed"], tau, duration: float):
    """The servo's goal ``tau`` s into a sweeping segment of ``duration`` s: the centre, ramped out and back, plus
    the multisine."""
    centre, sine = sweep
    ramp = min(SERVO_RAMP_S, duration / 3.0)
    tau = np.asarray(tau, float)
    return centre * _smooth(tau / ramp) * _smooth((duration - tau) / ramp) + sine(tau)


def plan_hanging(seconds: float = 60.0, amplitude: float = 1.0) -> ExcitationPlan:
    """The robot hung up with its feet free: every joint swept at once around the standing pose.

    ``stand`` (1.5 s), then ``hang`` (the rest): one multisine per joint (interleaved frequencies per joint,
    0.3-8 Hz, peak 0.1/0.2/0.2 rad for hip/thigh/calf, the four legs in different phases), kp 30, kd 1."""
    if not 0.0 < amplitude <= 1.0:
        raise ValueError(f"plan_hanging: amplitude {amplitude} outside (0, 1]")
    if seconds < 5.0:
        raise ValueError(f"plan_hanging: {seconds} s is too short (at least 5 s)")
    q_stand = go2.STAND_Q.copy()
    stand = 1.5
    dur = seconds - stand
    segs = (Segment("stand", 0.0, stand, "stand"), Segment("hang", stand, seconds, "hang"))
    idx = np.arange(12)
    sines = [Multisine.make(HANG_FREQS[(j % 3)::3], amplitude * float(HANG_PEAK[j % 3]), dur,
                            phase0=0.9 * (j // 3) + 0.4 * (j % 3)) for j in range(12)]
    return ExcitationPlan("hanging", segs, {"stand": (q_stand, q_stand), "hang": (q_stand, q_stand)},
                          {"hang": (idx, sines)}, {"stand": np.full(12, SWING_KP), "hang": np.full(12, SWING_KP)},
                          hanging=True)


WALK_STAIRS = ((0.2, 0.0, 0.0), (0.4, 0.0, 0.0), (0.0, 0.0, 0.0), (-0.2, 0.0, 0.0), (0.0, 0.15, 0.0),
               (0.0, -0.15, 0.0), (0.0, 0.0, 0.5), (0.0, 0.0, -0.5), (0.0, 0.0, 0.0))  # m/s, m/s, rad/s


def plan_walk(seconds: float = 20.0) -> ExcitationPlan:
    """The walking velocity staircase (module doc): ``stand`` 1.5 s, then one ``walk`` segment per step of
    :data:`WALK_STAIRS`, the rest of ``seconds`` shared equally (at least 1 s a step)."""
    stand = 1.5
    step = (seconds - stand) / len(WALK_STAIRS)
    if step < 1.0:
        raise ValueError(f"plan_walk: {seconds} s is too short (at least {stand + len(WALK_STAIRS):.1f} s)")
    q = go2.STAND_Q.copy()
    segs = [Segment("stand", 0.0, stand, "stand")]
    poses, kps, vel = {"stand": (q, q)}, {"stand": np.full(12, STAND_KP)}, {}
    for i, v in enumerate(WALK_STAIRS):
        name = f"walk_{i}"
        segs.append(Segment(name, round(stand + i * step, 6), round(stand + (i + 1) * step, 6), "walk"))
        poses[name], kps[name], vel[name] = (q, q), np.full(12, STAND_KP), tuple(float(x) for x in v)
    return ExcitationPlan("walk", tuple(segs), poses, {}, kps, _velocity=vel)


PLANS = {"floor": plan_floor, "hanging": plan_hanging, "walk": plan_walk}


def check_plan(plan: ExcitationPlan, dt: float = 0.002) -> dict:
    """Sample ``plan`` every ``dt`` s and check the safety bounds of the module doc; returns the worst values.

    Raises ``ValueError`` naming the first bound broken."""
    # every tick's command at once (what plan.command gives tick by tick: targets, their central-difference speeds,
    # the segment's gains)
    ts = np.arange(0.0, plan.duration_s, dt)
    lo, hi = go2.JOINT_RANGES[:, 0], go2.JOINT_RANGES[:, 1]
    worst = dict(max_speed=0.0, max_tick_torque=0.0, min_clearance_m=np.inf, min_range_margin=np.inf)
    which = plan.segment_indices(ts)
    h = 1e-4
    q = plan.q_targets(ts)
    dq = (plan.q_targets(ts + h) - plan.q_targets(ts - h)) / (2.0 * h)
    dq[~((ts > 0.0) & (ts < plan.duration_s))] = 0.0
    kp = np.stack([plan._kp[plan.segments[i].name] for i in which]) if len(ts) else np.zeros((0, 12))
    held = np.array([plan.segments[i].kind != "walk" for i in which], bool)  # walk: the controller's own limits
    if held.any():
        worst["max_speed"] = float(np.max(np.abs(dq[held])))
        worst["min_range_margin"] = float(np.min(np.minimum(q[held] - lo, hi - q[held])))
    step = held[1:] & held[:-1]  # the PD torque a target step between two held ticks asks for
    if step.any():
        worst["max_tick_torque"] = float(np.max(kp[1:][step] * np.abs(q[1:][step] - q[:-1][step])))
    for k in np.flatnonzero(held):
        seg = plan.segments[which[k]]
        if seg.lifted is not None and not plan.hanging and seg.kind == "sweep":
            leg = go2.UNITREE_LEGS.index(seg.lifted)
            others = [i for i in range(4) if i != leg]
            z_stance = np.mean([foot_position(i, q[k, 3 * i:3 * i + 3])[2] for i in others])
            z = foot_position(leg, q[k, 3 * leg:3 * leg + 3])[2]
            worst["min_clearance_m"] = min(worst["min_clearance_m"], float(z - z_stance))
    lifted = {s.lifted for s in plan.segments if s.lifted is not None}
    if any(s.lifted is not None and s.kind == "stand" for s in plan.segments):
        raise ValueError("check_plan: a stand segment with a lifted leg")
    if worst["max_speed"] > MAX_TARGET_SPEED:
        raise ValueError(f"check_plan: target speed {worst['max_speed']:.2f} rad/s above {MAX_TARGET_SPEED}")
    if worst["min_range_margin"] < 0.1:
        raise ValueError(f"check_plan: a target {worst['min_range_margin']:.3f} rad from its joint limit")
    if worst["max_tick_torque"] > MAX_TICK_TORQUE:
        raise ValueError(f"check_plan: a target step asks for {worst['max_tick_torque']:.2f} N m in one tick")
    if not plan.hanging and worst["min_clearance_m"] < MIN_CLEARANCE_M:
        raise ValueError(f"check_plan: lifted foot {worst['min_clearance_m']:.3f} m above the floor")
    if plan.sweeps_servo:
        from talk2escape.sim.payload import SERVO_RANGE

        angle = np.array([plan.servo_angle(float(t)) for t in ts])
        worst["servo_range_rad"] = [round(float(angle.min()), 3), round(float(angle.max()), 3)]
        worst["servo_max_speed"] = float(np.max(np.abs(np.diff(angle)))) / dt
        if angle.min() < SERVO_RANGE[0] + 0.05 or angle.max() > SERVO_RANGE[1] - 0.05:
            raise ValueError(f"check_plan: the servo sweep {worst['servo_range_rad']} rad leaves the servo's range "
                             f"({SERVO_RANGE[0]:.2f}, {SERVO_RANGE[1]:.2f})")
        if worst["servo_max_speed"] > MAX_SERVO_SPEED:
            raise ValueError(f"check_plan: servo speed {worst['servo_max_speed']:.2f} rad/s above {MAX_SERVO_SPEED}")
    worst["legs_lifted"] = sorted(lifted)
    return worst
