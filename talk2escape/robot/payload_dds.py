"""The servo camera over DDS: a server next to the payload, a client on the deployment side.

``PayloadServer`` wraps anything with the payload ports of the :class:`~talk2escape.robot.interface.Robot`
protocol (``command_servo``, ``read_servo``, ``grab_frame``): the MuJoCo ``SimGo2`` in the simulator
bridge, the Dynamixel + RealSense drivers of :mod:`talk2escape.robot.payload_hw` on the robot. It
publishes frames and servo state from its own threads and applies servo commands; ``PayloadClient``
gives the deployment side the same three ports back. Types and topics: :mod:`talk2escape.robot.payload_msgs`.

Both assume the process already called ``unitree_sdk2py.core.channel.ChannelFactoryInitialize(domain,
iface)``: they create their readers and writers on the SDK's participant, so one process shares one
domain with the Unitree topics. The SDK allows one domain per process.

Quality of service, and why:

- frames: reliable (a 640x480 frame is ~2 MB, about 1,500 UDP fragments; best effort loses whole frames
  whenever one fragment is dropped, which a socket buffer overflow does on a busy host), keep-last 2 on
  the writer (so lost fragments of the previous frame can be resent), keep-last 1 on the reader (only
  the newest frame matters), and a short ``max_blocking_time``: a subscriber that
  stops acknowledging (a stalled or suspended process) can hold up a write for at most that long, and
  only in the frame thread; the write then fails and is counted, the frame skipped.
- servo state: best effort, keep-last 1 (a 100 Hz stream of small samples: the next one replaces a lost one).
- servo commands: reliable, transient-local, keep-last 1: the newest command reaches a server that
  (re)starts after it was sent, and a command sent before discovery finished is not lost.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional, Protocol

from talk2escape.robot.interface import CameraFrame, ServoState
from talk2escape.robot.payload_msgs import (
    FRAME_TOPIC,
    SERVO_CMD_TOPIC,
    SERVO_STATE_TOPIC,
    PayloadFrame_,
    ServoCmd_,
    ServoState_,
    frame_to_msg,
    msg_to_frame,
    msg_to_servo_state,
    servo_cmd_msg,
    servo_state_to_msg,
)

log = logging.getLogger(__name__)

FRAME_WRITE_BLOCK_S = 0.05  # longest a frame write may wait on a subscriber that does not acknowledge
SERVE_HINT = ("is `t2e payload serve` running on the robot (or `t2e sim serve` for the simulator), "
              "on this domain and network?")


class PayloadTimeout(TimeoutError):
    """A payload topic did not deliver in time; the message names the topic."""


class ServoCamera(Protocol):
    """The payload ports of the Robot protocol."""

    def command_servo(self, angle: float) -> None: ...

    def read_servo(self) -> ServoState: ...

    def grab_frame(self) -> CameraFrame: ...


def sdk_participant():
    """The DomainParticipant that ``ChannelFactoryInitialize`` created (one per process)."""
    try:
        from unitree_sdk2py.core.channel import ChannelFactory
    except ImportError as e:  # pragma: no cover - depends on the install
        raise RuntimeError(f"unitree_sdk2py is not installed ({e}): pip install '.[hardware]'") from None
    participant = getattr(ChannelFactory, "_ChannelFactory__participant", None)
    if participant is None:
        raise RuntimeError("DDS is not initialised: call unitree_sdk2py.core.channel."
                           "ChannelFactoryInitialize(domain_id, network_interface) before the payload server/client")
    return participant


def _qos(kind: str):
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.util import duration

    if kind in ("frame_writer", "frame_reader"):
        # The writer keeps the previous frame too, so fragments of frame N lost on the way can still
        # be resent while N+1 goes out: with a depth of 1, N+1 evicts N and N is lost whole
        # (measured: 12 of 80 640x480 frames missed at 10 Hz on loopback; none with 2 or 3).
        depth = 2 if kind == "frame_writer" else 1
        return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=FRAME_WRITE_BLOCK_S)),
                   Policy.History.KeepLast(depth), Policy.Durability.Volatile)
    if kind == "servo_state":
        return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), Policy.Durability.Volatile)
    if kind == "servo_cmd":
        return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=20)),
                   Policy.History.KeepLast(1), Policy.Durability.TransientLocal)
    raise ValueError(kind)


def _topics(participant) -> dict[str, Any]:
    from cyclonedds.topic import Topic

    return {"frame": Topic(participant, FRAME_TOPIC, PayloadFrame_),
            "servo_state": Topic(participant, SERVO_STATE_TOPIC, ServoState_),
            "servo_cmd": Topic(participant, SERVO_CMD_TOPIC, ServoCmd_)}


@dataclass
class PayloadServerStats:
    frames_published: int = 0
    frames_failed: int = 0  # grab_frame raised
    frame_writes_failed: int = 0  # the write timed out on a subscriber that did not acknowledge
    frame_overruns: int = 0  # a grab + write took longer than the frame period
    servo_states_published: int = 0
    servo_reads_failed: int = 0
    commands_applied: int = 0
    commands_rejected: int = 0  # command_servo raised (out of range, bus error)
    last_error: str = ""


class _Periodic(threading.Thread):
    """Calls ``fn`` every ``period`` s (monotonic deadlines; a late tick is skipped, not queued)."""

    def __init__(self, name: str, period: float, fn: Callable[[], None], stop: threading.Event,
                 on_overrun: Callable[[], None] = lambda: None):
        super().__init__(name=name, daemon=True)
        self.period, self.fn, self.stop_event, self.on_overrun = period, fn, stop, on_overrun

    def run(self) -> None:
        next_t = time.monotonic()
        while not self.stop_event.is_set():
            self.fn()
            next_t += self.period
            now = time.monotonic()
            if now > next_t:
                self.on_overrun()
                next_t = now  # skip the missed ticks instead of bursting to catch up
            self.stop_event.wait(max(0.0, next_t - now))


class PayloadServer:
    """Publishes ``servo_camera``'s frames and servo state on DDS and applies servo commands from it.

    ``clock`` gives the robot's time in seconds (simulated time in the bridge, the robot's clock on
    hardware): it stamps every sample. Frames are grabbed and written in one thread at
    ``frame_rate_hz``, servo state (and pending commands) in another at ``servo_rate_hz``; the caller
    is never blocked, and a subscriber that falls behind costs at most ``FRAME_WRITE_BLOCK_S`` per
    frame in the frame thread. ``servo_camera`` must tolerate calls from those two threads (the
    simulator bridge guards its MjData with a lock; the hardware payload has its own).
    """

    def __init__(self, servo_camera: ServoCamera, clock: Callable[[], float], frame_rate_hz: float = 10.0,
                 servo_rate_hz: float = 100.0):
        if not (frame_rate_hz > 0 and servo_rate_hz > 0):
            raise ValueError(f"payload server: rates must be positive (frame {frame_rate_hz} Hz, "
                             f"servo {servo_rate_hz} Hz)")
        self.servo_camera = servo_camera
        self.clock = clock
        self.frame_period = 1.0 / frame_rate_hz
        self.servo_period = 1.0 / servo_rate_hz
        self.stats = PayloadServerStats()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._seq = 0
        self._entities: dict[str, Any] = {}
        self._warned: set[str] = set()

    # ---- lifecycle ----------------------------------------------------------------------------
    def start(self) -> "PayloadServer":
        if self._threads:
            return self
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader

        participant = sdk_participant()
        topics = _topics(participant)
        self._entities = {
            "topics": topics,
            "frame": DataWriter(participant, topics["frame"], _qos("frame_writer")),
            "servo_state": DataWriter(participant, topics["servo_state"], _qos("servo_state")),
            "servo_cmd": DataReader(participant, topics["servo_cmd"], _qos("servo_cmd")),
        }
        self._stop.clear()
        self._threads = [
            _Periodic("payload-frames", self.frame_period, self._frame_tick, self._stop, self._count_overrun),
            _Periodic("payload-servo", self.servo_period, self._servo_tick, self._stop),
        ]
        for t in self._threads:
            t.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout)
        self._threads = []
        self._entities = {}  # cyclonedds deletes the writers/readers with their last reference

    def __enter__(self) -> "PayloadServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return bool(self._threads) and all(t.is_alive() for t in self._threads)

    # ---- threads ------------------------------------------------------------------------------
    def _count_overrun(self) -> None:
        self.stats.frame_overruns += 1

    def _error(self, key: str, err: BaseException) -> None:
        self.stats.last_error = f"{key}: {err}"
        if key not in self._warned:  # once per kind: a failing camera at 10 Hz must not flood the log
            self._warned.add(key)
            log.warning("payload server: %s: %s", key, err)

    def _frame_tick(self) -> None:
        try:
            frame = self.servo_camera.grab_frame()
            msg = frame_to_msg(frame, self._seq)
        except Exception as e:  # a camera timeout must not kill the thread: count it, try next tick
            self.stats.frames_failed += 1
            self._error("grab_frame", e)
            return
        try:
            self._entities["frame"].write(msg)
        except Exception as e:
            self.stats.frame_writes_failed += 1
            self._error("frame write", e)
            return
        self._seq += 1
        self.stats.frames_published += 1

    def _servo_tick(self) -> None:
        self._apply_commands()
        try:
            state = self.servo_camera.read_servo()
            stamp = self.clock()
        except Exception as e:
            self.stats.servo_reads_failed += 1
            self._error("read_servo", e)
            return
        try:
            self._entities["servo_state"].write(servo_state_to_msg(state, stamp))
            self.stats.servo_states_published += 1
        except Exception as e:  # best effort never blocks; a failure here is a DDS error
            self._error("servo state write", e)

    def _apply_commands(self) -> None:
        try:
            samples = self._entities["servo_cmd"].take(8)
        except Exception as e:
            self._error("servo command take", e)
            return
        cmds = [s for s in samples if isinstance(s, ServoCmd_)]
        if not cmds:
            return
        cmd = cmds[-1]  # keep-last: the newest command wins
        try:
            self.servo_camera.command_servo(float(cmd.angle))
            self.stats.commands_applied += 1
        except Exception as e:
            self.stats.commands_rejected += 1
            self._error("command_servo", e)


class PayloadClient:
    """The payload ports of the Robot protocol, served over DDS by a :class:`PayloadServer`.

    ``timeout_s`` bounds every wait (first sample, a fresh frame); a topic that does not deliver in
    time raises :class:`PayloadTimeout` naming it.
    """

    def __init__(self, timeout_s: float = 2.0):
        from cyclonedds.core import Listener
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader

        self.timeout_s = float(timeout_s)
        participant = sdk_participant()
        self._topics = _topics(participant)
        self._cond = threading.Condition()
        self._frame_msg: Optional[PayloadFrame_] = None
        self._frame_arrival = 0.0
        self._frames_received = 0
        self._servo: Optional[ServoState_] = None
        self._servo_arrival = 0.0
        self._closed = False
        self._listeners = [Listener(on_data_available=self._on_frame), Listener(on_data_available=self._on_servo)]
        self._frame_reader = DataReader(participant, self._topics["frame"], _qos("frame_reader"), self._listeners[0])
        self._servo_reader = DataReader(participant, self._topics["servo_state"], _qos("servo_state"),
                                        self._listeners[1])
        self._cmd_writer = DataWriter(participant, self._topics["servo_cmd"], _qos("servo_cmd"))

    # ---- DDS callbacks (cyclonedds' receive thread) -----------------------------------------
    def _on_frame(self, reader) -> None:
        try:
            samples = [s for s in reader.take(4) if isinstance(s, PayloadFrame_)]
        except Exception as e:  # a malformed sample: skip it, the next one may be fine
            log.warning("%s: could not read a sample: %s", FRAME_TOPIC, e)
            return
        if samples:
            with self._cond:
                self._frame_msg = samples[-1]
                self._frame_arrival = time.monotonic()
                self._frames_received += len(samples)
                self._cond.notify_all()

    def _on_servo(self, reader) -> None:
        try:
            samples = [s for s in reader.take(8) if isinstance(s, ServoState_)]
        except Exception as e:
            log.warning("%s: could not read a sample: %s", SERVO_STATE_TOPIC, e)
            return
        if samples:
            with self._cond:
                self._servo = samples[-1]
                self._servo_arrival = time.monotonic()
                self._cond.notify_all()

    # ---- the payload ports --------------------------------------------------------------------
    def wait_ready(self, timeout: Optional[float] = None) -> None:
        """Wait until both the frame and the servo-state topics have delivered a sample."""
        timeout = self.timeout_s if timeout is None else float(timeout)
        deadline = time.monotonic() + timeout
        with self._cond:
            for topic, have in ((SERVO_STATE_TOPIC, lambda: self._servo is not None),
                                (FRAME_TOPIC, lambda: self._frame_msg is not None)):
                if not self._cond.wait_for(have, max(0.0, deadline - time.monotonic())):
                    raise PayloadTimeout(f"no {topic} within {timeout:g} s: {SERVE_HINT}")

    def command_servo(self, angle: float) -> None:
        """Send the servo a goal angle (rad, CCW positive from the body heading); it returns at once."""
        with self._cond:
            stamp = float(self._servo.stamp) if self._servo is not None else 0.0
        self._cmd_writer.write(servo_cmd_msg(float(angle), stamp))

    def read_servo(self) -> ServoState:
        """The newest servo state; waits up to ``timeout_s`` for the first, and refuses a stale one."""
        with self._cond:
            if not self._cond.wait_for(lambda: self._servo is not None, self.timeout_s):
                raise PayloadTimeout(f"no {SERVO_STATE_TOPIC} within {self.timeout_s:g} s: {SERVE_HINT}")
            age = time.monotonic() - self._servo_arrival
            if age > self.timeout_s:
                raise PayloadTimeout(f"{SERVO_STATE_TOPIC} stale: the last sample arrived {age:.1f} s ago: "
                                     f"{SERVE_HINT}")
            return msg_to_servo_state(self._servo)

    def grab_frame(self, newer_than: Optional[float] = None, timeout: Optional[float] = None) -> CameraFrame:
        """The newest frame; with ``newer_than`` (robot-clock seconds), the first one stamped after it.

        Waits up to ``timeout`` (default ``timeout_s``). Without ``newer_than`` a frame that arrived
        more than ``timeout_s`` ago counts as stale and is waited past, like a missing one.
        """
        timeout = self.timeout_s if timeout is None else float(timeout)
        deadline = time.monotonic() + timeout

        def fresh() -> bool:
            m = self._frame_msg
            if m is None:
                return False
            if newer_than is not None:
                return float(m.stamp) > newer_than
            return time.monotonic() - self._frame_arrival <= self.timeout_s

        with self._cond:
            while not fresh():
                left = deadline - time.monotonic()
                if left <= 0:
                    if self._frame_msg is None:
                        raise PayloadTimeout(f"no {FRAME_TOPIC} within {timeout:g} s: {SERVE_HINT}")
                    last = float(self._frame_msg.stamp)
                    want = f"stamped after t={newer_than:.3f} s" if newer_than is not None else "fresh"
                    raise PayloadTimeout(f"no {FRAME_TOPIC} {want} within {timeout:g} s (last one: t={last:.3f} s, "
                                         f"{time.monotonic() - self._frame_arrival:.1f} s ago): {SERVE_HINT}")
                # the wait also wakes on servo samples; a bounded wait re-checks staleness
                self._cond.wait(min(left, 0.1))
            msg = self._frame_msg
        return msg_to_frame(msg)

    @property
    def frames_received(self) -> int:
        return self._frames_received

    def latest_servo_stamp(self) -> Optional[float]:
        """Robot-clock time of the newest servo state (None before the first)."""
        with self._cond:
            return None if self._servo is None else float(self._servo.stamp)

    def close(self) -> None:
        self._closed = True
        self._frame_reader = self._servo_reader = self._cmd_writer = None


class LockedPayload:
    """A servo camera whose three ports run under ``lock``: for a ``SimGo2`` that another thread steps
    (the physics thread takes the same lock around ``step``), since MjData is not thread-safe."""

    def __init__(self, servo_camera: ServoCamera, lock: Optional[threading.Lock] = None):
        self.inner = servo_camera
        self.lock = lock if lock is not None else threading.Lock()

    def command_servo(self, angle: float) -> None:
        with self.lock:
            self.inner.command_servo(angle)

    def read_servo(self) -> ServoState:
        with self.lock:
            return self.inner.read_servo()

    def grab_frame(self) -> CameraFrame:
        with self.lock:
            return self.inner.grab_frame()


class LowStateClock:
    """The robot's clock on the onboard computer: ``tick * tick_s`` of the newest ``rt/lowstate``.

    The deployment side compares frame stamps with the robot's time (``grab_frame(newer_than=...)``),
    so the payload stamps in the same clock. Between samples (and if the stream stops) the time
    runs on with the host's monotonic clock from the last sample taken. Samples are taken only when
    the clock is read (keep-last 1), so the 500 Hz stream costs a deserialisation per read, not per packet.
    """

    TOPIC = "rt/lowstate"

    def __init__(self, tick_s: float = 0.001, wait_s: float = 2.0):
        from cyclonedds.qos import Policy, Qos
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowState_

        participant = sdk_participant()
        self.tick_s = float(tick_s)
        self._lock = threading.Lock()
        self._reader = DataReader(participant, Topic(participant, self.TOPIC, LowState_),
                                  Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1)))
        self._base: Optional[tuple[float, float]] = None  # (robot time, host monotonic) of the newest sample
        deadline = time.monotonic() + wait_s
        while self._take() is None:
            if time.monotonic() > deadline:
                raise PayloadTimeout(f"no {self.TOPIC} within {wait_s:g} s to take the robot clock from: is the "
                                     "Go2 on and this its network interface? (or stamp with the host clock)")
            time.sleep(0.01)

    def _take(self) -> Optional[tuple[float, float]]:
        samples = [s for s in self._reader.take(4) if hasattr(s, "tick")]
        if samples:
            self._base = (int(samples[-1].tick) * self.tick_s, time.monotonic())
        return self._base

    def __call__(self) -> float:
        with self._lock:
            robot_t, host_t = self._take()
            # a sample is up to a period old when taken: never let the time step back because of it
            self._last = max(getattr(self, "_last", -math.inf), robot_t + (time.monotonic() - host_t))
            return self._last
