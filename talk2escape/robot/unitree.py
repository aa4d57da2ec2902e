"""The real Unitree Go2 behind the :class:`~talk2escape.robot.interface.Robot` protocol, over DDS.

``UnitreeGo2`` talks to the robot as Unitree SDK2 does (CycloneDDS, ``ChannelFactoryInitialize(domain,
interface)``): it subscribes ``rt/lowstate`` (``unitree_go.msg.dds_.LowState_``) and publishes
``rt/lowcmd`` (``LowCmd_``) with head 0xFE 0xEF, level flag 0xFF, mode 0x01 on the 12 leg motors (the 8
unused slots idle) and Unitree's CRC on every packet. The leg order is Unitree's natively, which is the
order of the whole stack: no remapping. The payload (servo camera) comes over the project's payload
topics (robot/payload_dds.py), the same way on the robot and from ``t2e sim serve``.

``step()`` paces the control loop to the wall clock at ``deploy.rate_hz`` and counts overruns;
``time`` is the robot's (LowState ``tick``, ms). Before low-level control, :meth:`release_sport_service`
asks the ``motion_switcher`` service to let go of the motors (Unitree's own example: ``CheckMode``
until no mode is active, ``StandDown`` then ``ReleaseMode``), and refuses to start, saying why, if it
cannot.

Safety: a :class:`Watchdog` thread, independent of the control loop, trips on a stale
``rt/lowstate`` (``deploy.stale_state_s``), a tilt past ``deploy.max_tilt_rad``, a joint velocity or
torque past its limit, the wireless controller's L2+B, or a cause reported by the caller (the estimator
diverging, Ctrl-C). A trip switches the motors to joint damping at once (kp 0, kd ``deploy.damping_kd``,
Unitree's passive mode) and latches: from then on only damping is sent, and the control loop's next
``read_state``/``step`` raises :class:`SafetyStop` naming the cause.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from talk2escape.config import DeployConfig, RunConfig
from talk2escape.robot import go2
from talk2escape.robot.interface import BaseEstimate, CameraFrame, CameraIntrinsics, LowCmd, LowState, ServoState
from talk2escape.robot.unitree_dds import (TOPIC_LOWCMD, TOPIC_LOWSTATE, TOPIC_SPORTMODESTATE, LatestSample,
                                           RawWriter, init_dds)
from talk2escape.robot.unitree_wire import (LOW_STATE_WIRE, SPORT_MODE_STATE_WIRE, DecodedLowState, decode_lowstate,
                                            decode_sportmodestate, estop_pressed, quat_to_rpy, LowCmdEncoder)

FOOT_CONTACT_THRESHOLD = 8.0  # foot_force above which a foot counts as touching (N in the simulator)


class RobotConnectionError(RuntimeError):
    """The robot is not there or not usable (no rt/lowstate, sport service not released, ...)."""


class SafetyStop(RuntimeError):
    """The watchdog switched the motors to damping; ``cause`` says why."""

    def __init__(self, cause: str):
        super().__init__(cause)
        self.cause = cause


def _decode_state(data: bytes) -> DecodedLowState:
    return decode_lowstate(LOW_STATE_WIRE.from_bytes(data))


def _lowstate(d: DecodedLowState) -> LowState:
    return LowState(q=d.q, dq=d.dq, tau_est=d.tau_est, imu_quat=d.quaternion, imu_gyro=d.gyroscope,
                    imu_accel=d.accelerometer, foot_force=d.foot_force,
                    foot_contact=d.foot_force > FOOT_CONTACT_THRESHOLD, tick=d.tick, time=d.tick * 1e-3)


@dataclass
class LoopStats:
    ticks: int = 0
    overruns: int = 0
    states_bad_crc: int = 0
    commands_sent: int = 0
    worst_lateness_ms: float = 0.0


TIPPING_RAD = 0.5  # roll or pitch past which a robot under --auto-recover counts as falling (joint limits off)


def tilt_cause(roll: float, pitch: float, limit: float) -> str:
    """The trip cause of a fall (the watchdog's and the navigation process's fall check say the same)."""
    return (f"tilt roll {math.degrees(roll):.0f} deg, pitch {math.degrees(pitch):.0f} deg past "
            f"{math.degrees(limit):.0f} deg (a fall): damping")


class Watchdog(threading.Thread):
    """Trips the robot to damping on a stale state or a state past the safety limits (own thread)."""

    def __init__(self, robot: "UnitreeGo2", period_s: float = 0.005):
        super().__init__(name="t2e-watchdog", daemon=True)
        self.robot = robot
        self.period_s = period_s
        self._stop = threading.Event()
        self.armed = threading.Event()  # checks run only once control has started
        self._over_since: dict[str, float] = {}
        self._shoved_until = -math.inf  # a shove holds the joint limits off until then (--auto-recover)

    def _held(self, name: str, over: bool, now: float, debounce_s: float) -> bool:
        """True once ``over`` has held for ``debounce_s`` (a one-sample contact impulse is not a runaway)."""
        if not over:
            self._over_since.pop(name, None)
            return False
        since = self._over_since.setdefault(name, now)
        return now - since >= debounce_s

    def check(self, judge_staleness: bool = True) -> str | None:
        r, dc = self.robot, self.robot.dcfg
        r._state.drain()
        age = r.state_age()
        if judge_staleness and age > r.stale_limit_s:
            return f"stale {TOPIC_LOWSTATE} for {age * 1e3:.0f} ms (limit {r.stale_limit_s * 1e3:.0f} ms): damping"
        d = r.latest
        if d is None:
            return None
        roll, pitch, _ = quat_to_rpy(d.quaternion)
        if max(abs(roll), abs(pitch)) > dc.max_tilt_rad and not dc.auto_recover:  # else the recovery stand's
            return tilt_cause(roll, pitch, dc.max_tilt_rad)
        now = time.monotonic()
        if dc.auto_recover and (max(abs(roll), abs(pitch)) > TIPPING_RAD or self._shoved(d, now) or r.recovering()):
            # shoved, tipping over, lying, or getting up: the legs of a falling robot swing fast and the
            # recovery stand folds them fast; the joint limits judge a runaway controller on a robot that stands
            for limit in ("velocity", "torque"):
                self._over_since.pop(limit, None)
            return self._estop(d)
        j = int(np.argmax(np.abs(d.dq)))
        if self._held("velocity", abs(d.dq[j]) > dc.max_joint_velocity, now, dc.limit_debounce_s):
            return f"joint {go2.MOTOR_NAMES[j]} at {d.dq[j]:.1f} rad/s past {dc.max_joint_velocity:g} rad/s: damping"
        ratio = np.abs(d.tau_est) / go2.TORQUE_LIMITS
        j = int(np.argmax(ratio))
        if self._held("torque", ratio[j] > dc.max_torque_ratio, now, dc.limit_debounce_s):
            return (f"joint {go2.MOTOR_NAMES[j]} torque {d.tau_est[j]:.1f} N m past "
                    f"{dc.max_torque_ratio:g} x its limit: damping")
        return self._estop(d)

    def _shoved(self, d, now: float) -> bool:
        """The trunk is being pushed (horizontal IMU acceleration past ``deploy.shove_accel`` for
        ``deploy.shove_hold_s``), or was within ``deploy.shove_grace_s``: the start of a fall."""
        dc = self.robot.dcfg
        a = d.accelerometer
        if self._held("shove", math.hypot(float(a[0]), float(a[1])) > dc.shove_accel, now, dc.shove_hold_s):
            self._shoved_until = now + dc.shove_grace_s
        return now < self._shoved_until

    @staticmethod
    def _estop(d) -> str | None:
        return "e-stop: L2+B on the wireless controller: damping" if estop_pressed(d.wireless_remote) else None

    def run(self) -> None:
        last = time.monotonic()
        grace_until = 0.0
        while not self._stop.wait(self.period_s):
            now = time.monotonic()
            if now - last > 4 * self.period_s:
                # this process itself was stalled (a long call holding the GIL): the samples that came
                # meanwhile are still queued behind it, so give the readers a moment before judging
                grace_until = now + 4 * self.period_s
            last = now
            r = self.robot
            if r.tripped is not None:
                if r.lowlevel:
                    r._send_damping()  # keep the stream of damping commands going: the motor board expects it
                continue
            if not self.armed.is_set():
                continue
            cause = self.check(judge_staleness=now >= grace_until)
            if cause is not None:
                r.trip(cause)
                import os
                if os.environ.get("T2E_DEBUG_TRIP"):
                    import sys
                    import traceback

                    text = "".join(f"--- thread {ident}\n" + "".join(traceback.format_stack(frame, limit=12))
                                   for ident, frame in sys._current_frames().items())
                    with open("/tmp/t2e_trip_stacks.txt", "w") as f:
                        f.write(text)

    def stop(self) -> None:
        self._stop.set()


class UnitreeGo2:
    """A Unitree Go2 on the network, as a :class:`~talk2escape.robot.interface.Robot`."""

    def __init__(self, cfg: RunConfig, network: str, domain_id: int = 0, payload=None, lowlevel: bool = True,
                 stale_limit_s: float | None = None, rate_hz: float | None = None):
        self.cfg = cfg
        self.dcfg: DeployConfig = cfg.deploy
        self.recovering: Callable[[], bool] = lambda: False  # the controller's recovery stand is under way
        # the controller next to the motors judges a silent robot at deploy.stale_state_s (50 ms)
        self.stale_limit_s = stale_limit_s if stale_limit_s is not None else self.dcfg.stale_state_s
        self.network, self.domain_id = network, domain_id
        self.dt = 1.0 / (rate_hz or self.dcfg.rate_hz)
        self.lowlevel = lowlevel
        self._tick_ms = max(1, round(self.dt * 1000))  # robot ticks (ms) per loop period
        init_dds(domain_id, network)
        from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowState_, SportModeState_

        self.stats = LoopStats()
        # the states of a late tick are queued, so a controller can be fed every one in order (its gait,
        # estimator and ramps count time in ticks)
        self._state = LatestSample(TOPIC_LOWSTATE, LowState_, self._decode_checked, keep=16)
        self._sport_state = LatestSample(TOPIC_SPORTMODESTATE, SportModeState_,
                                         lambda b: decode_sportmodestate(SPORT_MODE_STATE_WIRE.from_bytes(b)))
        self._writer: RawWriter | None = None  # created only once low-level control starts
        self._lock = threading.Lock()
        self.tripped: str | None = None
        self.trip_state_age_ms: float | None = None
        self.external_trip = None  # () -> cause | None: another watchdog's verdict (the controller process)
        self._deadline: float | None = None
        self._read_count = 0
        self._read_tick: int | None = None
        self.payload = payload
        self._last_frame_stamp = -math.inf
        self._last_frame: CameraFrame | None = None
        self.watchdog = Watchdog(self)
        self.watchdog.start()
        self._sport_client = None
        self.frame_timeout_s = self.dcfg.payload_timeout_s  # how long a capture waits for a fresh frame

    # ---- state ----------------------------------------------------------------------------------
    def _decode_checked(self, data: bytes) -> DecodedLowState:
        d = _decode_state(data)
        if not d.crc_ok:
            self.stats.states_bad_crc += 1
            raise ValueError("bad CRC")  # LatestSample drops it
        return d

    @property
    def latest(self) -> DecodedLowState | None:
        return self._state.value

    def state_age(self) -> float:
        """Wall seconds since the newest rt/lowstate arrived (inf before the first)."""
        return time.monotonic() - self._state.t_arrival if self._state.count else math.inf

    def wait_for_state(self, timeout: float = 2.0) -> DecodedLowState:
        if not self._state.wait_newer(0, timeout):
            raise RobotConnectionError(
                f"no {TOPIC_LOWSTATE} on interface {self.network}, domain {self.domain_id} within {timeout:g} s: "
                "is the robot (or `t2e sim serve`) on this network and domain?")
        return self.latest

    def measure_state_rate(self, window_s: float) -> float:
        """rt/lowstate samples per second over ``window_s`` (taking them as they come)."""
        self._state.drain()
        n0, t0 = self._state.count, time.monotonic()
        while time.monotonic() - t0 < window_s:
            time.sleep(0.0005)
            self._state.drain()
        return (self._state.count - n0) / (time.monotonic() - t0)

    def freshest_state_age(self, window_s: float = 0.1) -> float:
        """The smallest :meth:`state_age` seen over ``window_s``: a robot that stopped streaming is stale
        at every look, while this process being descheduled for a moment (a busy machine) is not."""
        best = math.inf
        t_end = time.monotonic() + window_s
        while True:
            self._state.drain()
            best = min(best, self.state_age())
            if best < 0.002 or time.monotonic() >= t_end:
                return best
            time.sleep(0.001)

    def sport_state(self):
        self._sport_state.drain()
        return self._sport_state.value

    # ---- Robot protocol -------------------------------------------------------------------------
    @property
    def time(self) -> float:
        d = self.latest
        return d.tick * 1e-3 if d is not None else 0.0

    def now(self) -> float:
        """The robot's clock at this moment: the newest state's tick plus the time since it arrived (what a
        log stamps a command with, on the same clock as the states)."""
        d = self.latest
        if d is None:
            return 0.0
        return d.tick * 1e-3 + (time.monotonic() - self._state.t_arrival)

    def read_state(self) -> LowState:
        if self.tripped is not None:
            raise SafetyStop(self.tripped)
        self._read_count = self._state.count
        d = self.latest
        if d is None:
            raise RobotConnectionError(f"no {TOPIC_LOWSTATE} yet")
        self._read_tick = d.tick
        return _lowstate(d)

    def read_states(self) -> list[LowState]:
        """Every state since the last call, oldest first (at least the newest): a controller that runs
        once per state catches up on the ones that came while it was busy."""
        if self.tripped is not None:
            raise SafetyStop(self.tripped)
        if self._read_tick is None:
            # the first read starts at the newest state: whatever queued before (while the sport service
            # was being released, seconds ago) describes a robot that has moved since (lain down)
            self._state.drain()
            self._state.take_pending()
            return [self.read_state()]
        pending = self._state.take_pending()
        last_tick = self._read_tick
        states = [d for d in pending if last_tick is None or d.tick > last_tick]
        if not states:
            return [self.read_state()]
        self._read_count = self._state.count
        self._read_tick = states[-1].tick
        return [_lowstate(d) for d in states]

    def write_command(self, cmd: LowCmd | None) -> None:
        if cmd is None or not self.lowlevel:
            return  # sport mode: the robot's own controller drives the motors
        for name in ("q", "dq", "kp", "kd", "tau"):
            if np.shape(getattr(cmd, name)) != (12,):
                raise ValueError(f"LowCmd.{name}: expected 12 values in Unitree order, got {np.shape(getattr(cmd, name))}")
        with self._lock:
            if self.tripped is not None:
                return  # latched: only the watchdog's damping goes out
            self._write(cmd)

    def _write(self, cmd: LowCmd) -> None:
        if self._writer is None:
            from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowCmd_

            self._writer = RawWriter(TOPIC_LOWCMD, LowCmd_)
            self._cmd_encoder = LowCmdEncoder()
        self._writer.write(self._cmd_encoder.encode(cmd.q, cmd.dq, cmd.kp, cmd.kd, cmd.tau))
        self.stats.commands_sent += 1

    def step(self) -> None:
        """Wait for the robot's next state: one control tick per rt/lowstate, so the loop runs at the
        robot's 500 Hz on its clock and the estimator never integrates the same sample twice. A tick
        whose work ran past its period counts as an overrun; a robot that falls silent is the
        watchdog's to judge (damping after ``deploy.stale_state_s``), and then this raises."""
        if self.tripped is not None:
            raise SafetyStop(self.tripped)
        now = time.monotonic()
        if self._deadline is not None:
            lateness = now - (self._deadline + self.dt)
            if lateness > 0:
                self.stats.overruns += 1
                self.stats.worst_lateness_ms = max(self.stats.worst_lateness_ms, lateness * 1e3)
        want = (self._read_tick + self._tick_ms) if self._read_tick is not None else None
        if want is not None and self._deadline is not None:
            # sleep to just before the state this loop wants, then poll: a poll every 0.1 ms for the whole
            # wait was most of the 500 Hz controller's CPU time, and a loop slower than the robot (the
            # navigation process at 100 Hz) would poll and decode each of the robot's states on the way
            robot_period = 1.0 / self.dcfg.rate_hz
            early = 1.5 * robot_period if self.dt > 1.5 * robot_period else 0.2 * robot_period
            wake = self._deadline + self.dt - early
            if wake > now:
                time.sleep(wake - now)
        while True:
            if not self._state.wait_newer(self._read_count, self.dt):
                cause = self.external_trip() if self.external_trip is not None else None
                if cause is not None and self.tripped is None:
                    self.trip(cause)  # the controller next to the motors has judged already
                if self.tripped is not None:
                    raise SafetyStop(self.tripped)
                if self.state_age() > self.stale_limit_s + 0.05 and not self.watchdog.armed.is_set():
                    raise RobotConnectionError(f"{TOPIC_LOWSTATE} stopped ({self.state_age() * 1e3:.0f} ms ago)")
                continue
            d = self.latest
            if want is None or d.tick >= want or d.tick < self._read_tick:  # (a robot reboot restarts ticks)
                break
            self._read_count = self._state.count  # a state inside this period: wait for the next
        self._deadline = self._state.t_arrival
        self.stats.ticks += 1
        if self.tripped is not None:
            raise SafetyStop(self.tripped)

    def command_servo(self, angle: float) -> None:
        self._need_payload().command_servo(angle)

    def read_servo(self) -> ServoState:
        return self._need_payload().read_servo()

    def grab_frame(self) -> CameraFrame:
        """The newest camera frame not handed out before; ``dropped`` when none has arrived since.

        Never blocks the control loop: the callers (four-view capture, depth odometry) wait for the
        next frame by running control ticks, as they do for a dropped frame in simulation.
        """
        from talk2escape.robot.payload_dds import PayloadTimeout

        p = self._need_payload()
        try:
            frame = p.grab_frame(newer_than=self._last_frame_stamp, timeout=0.0)
        except PayloadTimeout:
            return self._no_frame()
        self._last_frame_stamp = frame.time
        self._last_frame = frame
        return frame

    def _no_frame(self) -> CameraFrame:
        last = self._last_frame
        c = self.cfg.camera
        h, w = (last.depth.shape if last is not None else (c.height, c.width))
        intr = last.intrinsics if last is not None else CameraIntrinsics(w, h, 1.0, 1.0, w / 2, h / 2)
        return CameraFrame(rgb=np.zeros((h, w, 3), np.uint8), depth=np.zeros((h, w), np.float32),
                           segmentation=np.zeros((h, w), np.int32), labels=("background",), intrinsics=intr,
                           servo_angle=float("nan"), time=self.time, pose_world=None, dropped=True)

    def _need_payload(self):
        if self.payload is None:
            raise RobotConnectionError("no payload: the servo camera topics are not connected")
        return self.payload

    # ---- safety ---------------------------------------------------------------------------------
    def arm(self) -> None:
        """Start the watchdog's checks (after pre-flight, before anything moves)."""
        from talk2escape.robot.unitree_dds import quiet_gc

        quiet_gc()
        self.watchdog.armed.set()

    def trip(self, cause: str) -> None:
        """Switch to damping at once and latch; the control loop's next call raises SafetyStop(cause)."""
        with self._lock:
            if self.tripped is None:
                self.tripped = cause
                self.trip_time = time.monotonic()
                self.trip_state_age_ms = self.state_age() * 1e3  # how long the robot had been silent
            self._send_damping_locked()

    def _send_damping(self) -> None:
        with self._lock:
            self._send_damping_locked()

    def _send_damping_locked(self) -> None:
        if self.lowlevel:
            self._write(LowCmd(kd=np.full(12, self.dcfg.damping_kd)))
        elif self._sport_client is not None:
            try:
                self._sport_client.Damp()
            except Exception:  # noqa: BLE001 - best effort: the robot may be gone
                pass

    # ---- the sport service --------------------------------------------------------------------
    def sport_client(self):
        if self._sport_client is None:
            from unitree_sdk2py.go2.sport.sport_client import SportClient

            sc = SportClient()
            sc.SetTimeout(3.0)
            sc.Init()
            self._sport_client = sc
        return self._sport_client

    def release_sport_service(self) -> None:
        """Unitree's sequence before low-level control: while a motion mode is active, StandDown and
        ReleaseMode, until CheckMode reports none. Raises RobotConnectionError saying why if it cannot."""
        from unitree_sdk2py.comm.motion_switcher.motion_switcher_client import MotionSwitcherClient

        msc = MotionSwitcherClient()
        msc.SetTimeout(3.0)
        msc.Init()
        sc = self.sport_client()
        deadline = time.monotonic() + self.dcfg.release_timeout_s
        while True:
            code, result = msc.CheckMode()
            if code != 0:
                raise RobotConnectionError(
                    f"motion_switcher CheckMode failed (code {code}): the robot's motion_switcher service does not "
                    "answer, so its sport controller cannot be released; refusing low-level control")
            if not (result or {}).get("name"):
                return
            if time.monotonic() > deadline:
                raise RobotConnectionError(
                    f"the sport service is still active (mode {result.get('name')!r}) after "
                    f"{self.dcfg.release_timeout_s:g} s of StandDown/ReleaseMode; refusing low-level control")
            sc.StandDown()
            self.wait_still(timeout=3.0, min_s=1.0)  # let it lie down fully before the motors go limp
            msc.ReleaseMode()
            time.sleep(0.5)

    def wait_still(self, timeout: float, min_s: float = 0.0, max_dq: float = 0.3) -> bool:
        """Wait until every joint has moved slower than ``max_dq`` for 0.3 s (at least ``min_s``)."""
        t0 = time.monotonic()
        still_since = None
        while time.monotonic() - t0 < timeout:
            d = self.latest
            now = time.monotonic()
            if d is not None and np.max(np.abs(d.dq)) < max_dq:
                still_since = still_since or now
                if now - still_since > 0.3 and now - t0 >= min_s:
                    return True
            else:
                still_since = None
            time.sleep(0.01)
        return False

    def close(self) -> None:
        self.watchdog.stop()


class SportModeLocomotion:
    """Locomotion by the Go2's own sport service, behind the ``LocomotionController`` interface the
    robot stack uses: velocity commands go out as ``SportClient.Move`` (at ``deploy.sport_move_hz``),
    the pose estimate comes from ``rt/sportmodestate``; no joint commands (``update`` returns None)."""

    def __init__(self, robot: UnitreeGo2, client=None, state=None):
        self.robot = robot
        self.sc = client if client is not None else robot.sport_client()
        self._state_source = state if state is not None else robot._sport_state  # a LatestSample
        self.command = np.zeros(3)
        self.mode = "balance"
        self.estimate = None
        self._sent = np.zeros(3)
        self._next_send = 0.0
        self._period = 1.0 / robot.dcfg.sport_move_hz
        self.sport_mode = None
        self.slipping = False  # a sport service does not report slips: the tracker keeps its speeds
        self.mpc_ms: list[float] = []

    def set_command(self, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> None:
        self.command = np.array([vx, vy, wz], float)

    def stop(self) -> None:
        self.set_command(0.0, 0.0, 0.0)

    def set_gait(self, name: str) -> None:
        pass

    def update(self, state: LowState):
        self._state_source.drain()
        s = self._state_source.value
        if s is not None:
            self.sport_mode = s.mode
            roll, pitch, yaw = s.rpy
            cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                                      math.cos(yaw), math.sin(yaw))
            R = np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                          [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                          [-sp, cp * sr, cp * cr]])
            omega = np.asarray(state.imu_gyro, float)
            self.estimate = BaseEstimate(pos=s.position.copy(), vel=s.velocity.copy(), R=R, omega_body=omega,
                                         rpy=np.array([roll, pitch, yaw]))
        now = time.monotonic()
        changed = np.any(np.abs(self.command - self._sent) > 1e-3)
        if now >= self._next_send or (changed and now >= self._next_send - 0.5 * self._period):
            self._next_send = now + self._period
            if np.any(self.command != 0.0) or np.any(self._sent != 0.0):
                # Move is a no-reply call: the control loop never waits for the robot's answer
                self.sc.Move(float(self.command[0]), float(self.command[1]), float(self.command[2]))
                self._sent = self.command.copy()
        return None
