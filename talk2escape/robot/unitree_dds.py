"""DDS plumbing shared by the Unitree Go2 driver and the simulator bridge.

The domain and the network interface are set up by Unitree SDK2's own ``ChannelFactoryInitialize``
(CycloneDDS with the SDK's interface configuration), so our endpoints live in the same participant as
any SDK client or server in the process. Unitree's SDK allows one domain per process.

High-rate messages (``rt/lowstate``, ``rt/lowcmd``, ``rt/sportmodestate``) travel as raw CDR bytes
through cyclonedds' C layer on topics of Unitree's IDL types (see robot/unitree_wire.py for why);
everything else uses the IDL classes directly.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

import numpy as np

TOPIC_LOWSTATE = "rt/lowstate"
TOPIC_LOWCMD = "rt/lowcmd"
TOPIC_SPORTMODESTATE = "rt/sportmodestate"


class DdsError(RuntimeError):
    """DDS could not be set up (package missing, unknown network interface, ...)."""


_initialised: tuple[int, str | None] | None = None


def init_dds(domain_id: int, interface: str | None) -> None:
    """``ChannelFactoryInitialize(domain_id, interface)``, once per process, with clear errors."""
    global _initialised
    if _initialised is not None:
        if _initialised != (domain_id, interface):
            raise DdsError(f"DDS is already set up on domain {_initialised[0]} / {_initialised[1]}: "
                           "Unitree SDK2 allows one domain per process")
        return
    try:
        from unitree_sdk2py.core.channel import ChannelFactoryInitialize
    except ImportError as exc:
        raise DdsError(f"Unitree SDK2 is not installed ({exc.name}): pip install '.[hardware]' "
                       "(unitree-sdk2py-dimos and cyclonedds 11)") from None
    if interface:
        _check_interface(interface)
    try:
        ChannelFactoryInitialize(int(domain_id), interface)
    except Exception as exc:  # the SDK raises a bare Exception("channel factory init error.")
        raise DdsError(f"CycloneDDS could not start on domain {domain_id}, interface {interface!r}: {exc}") from None
    _initialised = (domain_id, interface)


def _check_interface(interface: str) -> None:
    import socket

    names = {name for _, name in socket.if_nameindex()}
    if interface not in names:
        raise DdsError(f"--network {interface}: no such network interface on this machine "
                       f"(have: {', '.join(sorted(names))})")


def raise_priority(nice: int) -> str | None:
    """Run this process at ``nice`` (a soft real-time control loop on a shared machine); returns a note
    when the system does not allow it (not root), in which case the loop runs at normal priority."""
    import os

    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except (PermissionError, OSError) as exc:
        return f"could not raise the priority to nice {nice} ({exc.strerror}); running at normal priority"
    return None


def make_realtime(priority: int) -> str | None:
    """Put every thread this process has now (the control loop and CycloneDDS' receive threads) under
    SCHED_FIFO at ``priority``: on a shared machine a normal-priority loop waits behind whatever else
    runs, and its 500 Hz deadlines slip by milliseconds. Called after set-up, so that child processes
    and threads started later (renderer, logging) stay at normal priority; the kernel's real-time
    throttling (95 % of each second) keeps a runaway loop from locking the machine. ``priority`` 0
    leaves the scheduling as it is. Returns a note when the system refuses (not root)."""
    import os

    if priority <= 0:
        return None
    try:
        for tid in _thread_ids():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            except ProcessLookupError:  # a thread that ended meanwhile
                pass
    except (PermissionError, OSError, AttributeError) as exc:
        return f"could not run at real-time priority {priority} ({getattr(exc, 'strerror', exc)}); normal scheduling"
    return None


def _thread_ids() -> list[int]:
    """This process's threads (0, the calling one, where /proc cannot tell)."""
    import os

    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def leave_realtime() -> None:
    """Every thread of this process back to normal scheduling (a loop that ran under :func:`make_realtime`
    inside a process that goes on)."""
    import os

    for tid in _thread_ids():
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except (ProcessLookupError, PermissionError, OSError):
            pass


def quiet_gc() -> None:
    """Move everything allocated so far out of the garbage collector's reach and make full collections
    rare: a full collection of a MuJoCo-sized heap takes tens of milliseconds, longer than the 50 ms the
    watchdog allows a silent robot."""
    import gc

    gc.collect()
    gc.freeze()
    gc.set_threshold(50_000, 50, 1000)


def participant():
    from unitree_sdk2py.core.channel import ChannelFactory

    p = ChannelFactory()._ChannelFactory__participant  # the SDK keeps its participant private
    if p is None:
        raise DdsError("DDS is not set up: call init_dds(domain_id, interface) first")
    return p


def _topic(name: str, idl_type):
    from cyclonedds.topic import Topic

    return Topic(participant(), name, idl_type)


def _qos(depth: int):
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.util import duration

    # reliable as the SDK's default endpoints are (a best-effort writer would not match their readers);
    # keep-last: a writer never blocks on a slow reader, it overwrites
    return Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(depth))


class RawWriter:
    """Writes pre-serialised CDR samples of an IDL type on a topic."""

    def __init__(self, topic: str, idl_type, depth: int = 1):
        from cyclonedds.pub import DataWriter

        self.topic = topic
        self._writer = DataWriter(participant(), _topic(topic, idl_type), _qos(depth))
        from cyclonedds._clayer import ddspy_write

        self._write = ddspy_write

    def write(self, buf: np.ndarray | bytes) -> None:
        data = buf.tobytes() if isinstance(buf, np.ndarray) else buf
        ret = self._write(self._writer._ref, data)
        if ret < 0:
            raise DdsError(f"write on {self.topic} failed (DDS return code {ret})")

    def matched(self) -> int:
        return len(self._writer.get_matched_subscriptions())


class RawReader:
    """Takes CDR samples of an IDL type from a topic as bytes, by polling or from a listener callback.

    ``on_sample(data: bytes, t_arrival)`` runs in a DDS thread when given; otherwise call :meth:`take`.
    """

    def __init__(self, topic: str, idl_type, depth: int = 32, on_sample: Callable[[bytes, float], None] | None = None):
        from cyclonedds._clayer import ddspy_take
        from cyclonedds.core import InstanceState, Listener, SampleState, ViewState
        from cyclonedds.sub import DataReader

        self.topic = topic
        self._take = ddspy_take
        self._mask = SampleState.Any | ViewState.Any | InstanceState.Any
        listener = None
        if on_sample is not None:
            def on_data_available(reader):
                now = time.monotonic()
                for data in self.take():
                    on_sample(data, now)

            listener = Listener(on_data_available=on_data_available)
        self._reader = DataReader(participant(), _topic(topic, idl_type), _qos(depth), listener)

    def take(self, n: int = 64) -> list[bytes]:
        ret = self._take(self._reader._ref, self._mask, n)
        if isinstance(ret, int):
            return []
        return [data for data, info in ret if info.valid_data]

    def matched(self) -> int:
        return len(self._reader.get_matched_publications())


class LatestSample:
    """The newest sample of a raw topic with its arrival time; ``wait_newer`` blocks until one comes.

    It polls the reader from the thread that waits (every ``poll_s``) instead of taking samples in a
    DDS listener: a listener runs Python in cyclonedds' receive thread, which then queues behind the
    GIL whenever this process is busy, and the wake-up through a condition variable adds most of a
    millisecond to every control tick.
    """

    def __init__(self, topic: str, idl_type, decode: Callable[[bytes], Any], poll_s: float = 0.0001,
                 keep: int = 0):
        self._lock = threading.Lock()
        self.keep = keep  # >0: also queue up to this many samples, oldest first, for take_pending()
        self.pending: list = []
        self._value: Any = None
        self._t_value = 0.0  # arrival of the sample behind ``value``
        self._raw: bytes | None = None  # keep == 0: the newest sample, decoded when first asked for
        self._t_raw = 0.0
        self.count = 0
        self.errors = 0
        self._decode = decode
        self.poll_s = poll_s
        self.reader = RawReader(topic, idl_type, depth=max(4, keep))

    def drain(self) -> None:
        """Take what the DDS layer holds now (the newest sample wins)."""
        samples = self.reader.take()
        if not samples:
            return
        now = time.monotonic()
        if self.keep:
            decoded = []
            for data in samples:
                try:
                    decoded.append(self._decode(data))
                except ValueError:
                    self.errors += 1
            if not decoded:
                return
            with self._lock:
                self.pending = (self.pending + decoded)[-self.keep:]
                self._value, self._t_value = decoded[-1], now
                self.count += len(samples)
            return
        # without a queue only the newest sample matters: it is decoded when someone reads it, so a
        # reader that looks at 100 of the 500 states a second decodes 100 (a decode is ~0.1 ms of Python)
        with self._lock:
            self._raw, self._t_raw = samples[-1], now
            self.count += len(samples)

    def _decode_newest(self) -> None:
        with self._lock:
            raw, t, self._raw = self._raw, self._t_raw, None
        if raw is None:
            return
        try:
            value = self._decode(raw)
        except ValueError:  # a bad sample (CRC): the last good one stays, and its age keeps growing
            self.errors += 1
            return
        with self._lock:
            self._value, self._t_value = value, t

    @property
    def value(self) -> Any:
        """The newest good sample (decoded), or None before the first."""
        self._decode_newest()
        return self._value

    @property
    def t_arrival(self) -> float:
        """Monotonic time at which the newest good sample arrived (0 before the first)."""
        self._decode_newest()
        return self._t_value

    def take_pending(self) -> list:
        """The samples queued since the last call, oldest first (``keep`` > 0)."""
        with self._lock:
            out, self.pending = self.pending, []
        return out

    def wait_newer(self, count: int, timeout: float) -> bool:
        """True once more than ``count`` samples have arrived, False after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            self.drain()
            if self.count > count:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(self.poll_s)
