"""The payload's own DDS types (servo camera): IDL structs under ``talk2escape.msg.dds_``.

The same three topics carry the payload in the field (``t2e payload serve`` on the robot's onboard
computer) and in simulation (the bridge, ``t2e sim serve``), so the deployment side reads both alike.

As IDL (what a C++ or ROS 2 peer would declare)::

    module talk2escape { module msg { module dds_ {
      @final struct PayloadFrame_ {
        double stamp;              // s, robot clock
        uint32 seq;
        float servo_angle;         // rad, measured, CCW positive relative to the body heading
        boolean dropped;           // the driver lost this frame: depth is all zero, do not use it
        uint32 width; uint32 height;
        float fx; float fy; float cx; float cy;   // pixels, OpenCV pinhole
        sequence<uint8> rgb;       // H x W x 3, row major
        sequence<uint16> depth;    // H x W, millimetres along the optical axis, 0 = no return (RealSense z16)
        sequence<int16> segmentation;   // H x W label ids into `labels`; empty on hardware
        sequence<string> labels;   // id -> name, 0 = background; empty on hardware
      };
      @final struct ServoState_ { double stamp; float angle; float velocity; float target; float torque; };
      @final struct ServoCmd_ { double stamp; float angle; };
    }; }; };

Why the fast path: cyclonedds' Python serialiser packs a ``sequence<uint8>`` element by element through
``struct`` and hands back a Python list: measured 186 ms to serialise and 26 ms to deserialise one
640x480 RGB image, and ``sequence<uint16>`` depth 28 ms + 33 ms (plus ~37 ms for ``tolist``). The
wire layout of a sequence of primitives is fixed (uint32 count, alignment, the elements in the
sample's byte order), so :func:`_install_fast_sequences` swaps the machines of the image members for
ones that copy numpy buffers in and out (well under a millisecond). The type (and its XTypes type
object, built from the annotations) is unchanged, so peers see ordinary ``sequence<...>`` members.
The swap checks itself with a round trip against the library's own machine at import and falls back
to the slow path (correct, only slower) if a future cyclonedds lays its machines out differently.
"""

# no `from __future__ import annotations`: cyclonedds resolves the member annotations at run time
import logging
import math
from dataclasses import dataclass

import cyclonedds.idl as idl
import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as types
import numpy as np

from talk2escape.robot.interface import CameraFrame, CameraIntrinsics, ServoState

log = logging.getLogger(__name__)

FRAME_TOPIC = "rt/t2e/payload/frame"
SERVO_STATE_TOPIC = "rt/t2e/payload/servo_state"
SERVO_CMD_TOPIC = "rt/t2e/payload/servo_cmd"

DEPTH_UNIT_M = 0.001  # one depth count is a millimetre (RealSense z16 at its default depth scale)
DEPTH_MAX_M = 65535 * DEPTH_UNIT_M  # farther than this cannot be sent: sent as 0 (no return)


@dataclass
@annotate.final
class PayloadFrame_(idl.IdlStruct, typename="talk2escape.msg.dds_.PayloadFrame_"):
    stamp: types.float64
    seq: types.uint32
    servo_angle: types.float32
    dropped: bool
    width: types.uint32
    height: types.uint32
    fx: types.float32
    fy: types.float32
    cx: types.float32
    cy: types.float32
    rgb: types.sequence[types.uint8]
    depth: types.sequence[types.uint16]
    segmentation: types.sequence[types.int16]
    labels: types.sequence[str]


@dataclass
@annotate.final
class ServoState_(idl.IdlStruct, typename="talk2escape.msg.dds_.ServoState_"):
    stamp: types.float64
    angle: types.float32
    velocity: types.float32
    target: types.float32
    torque: types.float32


@dataclass
@annotate.final
class ServoCmd_(idl.IdlStruct, typename="talk2escape.msg.dds_.ServoCmd_"):
    stamp: types.float64
    angle: types.float32


# ---- fast (de)serialisation of the image members ------------------------------------------------
class _NumpySequenceMachine:
    """A ``sequence<primitive>`` machine that reads and writes numpy buffers in one copy.

    Serialises a numpy array, ``bytes`` (uint8 only) or a list (delegated to the library's machine);
    deserialises to a read-only 1-D numpy array in native byte order.
    """

    def __init__(self, original, dtype: str):
        self.original = original
        self.alignment = original.alignment
        self.size = original.size
        self.dtype = np.dtype(dtype)

    def serialize(self, buffer, value, *args, **kwargs):
        if isinstance(value, list):
            return self.original.serialize(buffer, value, *args, **kwargs)
        if isinstance(value, (bytes, bytearray, memoryview)):
            if self.size != 1:
                raise TypeError(f"raw bytes only for sequences of 1-byte elements, not {self.dtype}")
            arr = np.frombuffer(value, np.uint8)
        else:
            arr = np.asarray(value)
        arr = np.ascontiguousarray(arr.ravel(), dtype=self.dtype.newbyteorder(buffer._endian))
        buffer.align(4)
        buffer.write("I", 4, arr.size)
        if arr.size:
            buffer.align(self.alignment)
            buffer.write_bytes(arr.tobytes())

    def deserialize(self, buffer, *args, **kwargs):
        buffer.align(4)
        n = buffer.read("I", 4)
        if not n:
            return np.zeros(0, self.dtype)
        buffer.align(self.alignment)
        raw = buffer.read_bytes(n * self.size)
        arr = np.frombuffer(raw, self.dtype.newbyteorder(buffer._endian))
        return arr if arr.dtype.isnative else arr.astype(self.dtype)

    def key_scan(self):
        return self.original.key_scan()

    def cdr_key_machine_op(self, skip):
        return self.original.cdr_key_machine_op(skip)

    def default_initialize(self):
        return np.zeros(0, self.dtype)


_FAST_MEMBERS = {"rgb": "u1", "depth": "u2", "segmentation": "i2"}
FAST_PATH = False  # set at import: whether the numpy machines are in use


def _install_fast_sequences() -> bool:
    idl_ = PayloadFrame_.__idl__
    idl_.populate()
    probe = PayloadFrame_(stamp=1.5, seq=7, servo_angle=0.25, dropped=False, width=3, height=2, fx=1.0, fy=2.0,
                          cx=3.0, cy=4.0, rgb=list(range(18)), depth=[0, 1, 65535, 1000, 2, 3],
                          segmentation=[0, -1, 300, 4, 5, 6], labels=["", "wall"])
    try:
        reference = {(v2, e): idl_.serialize(probe, use_version_2=v2, endianness=e)
                     for v2 in (False, True) for e in (idl.Endianness.Little, idl.Endianness.Big)}
        machines = [m for m in (idl_.v1_machine, idl_.v2_machine) if m is not None]
        originals = []
        for m in machines:
            members = m.members_machines
            originals.append(dict(members))
            for name, dtype in _FAST_MEMBERS.items():
                members[name] = _NumpySequenceMachine(members[name], dtype)
        try:
            for (v2, e), ref in reference.items():
                fast = PayloadFrame_(**{**probe.__dict__, "rgb": np.arange(18, dtype=np.uint8),
                                        "depth": np.array(probe.depth, np.uint16),
                                        "segmentation": np.array(probe.segmentation, np.int16)})
                data = idl_.serialize(fast, use_version_2=v2, endianness=e)
                back = PayloadFrame_.deserialize(data)
                if data != ref or list(back.depth) != probe.depth or list(back.segmentation) != probe.segmentation \
                        or list(back.rgb) != probe.rgb or back.labels != probe.labels:
                    raise ValueError(f"fast path differs from cyclonedds' (xcdr{2 if v2 else 1}, {e})")
        except Exception:
            for m, orig in zip(machines, originals):
                m.members_machines.clear()
                m.members_machines.update(orig)
            raise
        return True
    except Exception as e:  # a cyclonedds whose internals moved: stay correct, only slower
        log.warning("payload frames use cyclonedds' slow sequence serialiser: %s", e)
        return False


FAST_PATH = _install_fast_sequences()


# ---- conversions between the robot interface and the wire ---------------------------------------
def depth_m_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """float32 metres -> uint16 millimetres (0 where there is no return or it cannot be represented)."""
    d = np.asarray(depth_m, np.float32)
    mm = np.rint(d * np.float32(1.0 / DEPTH_UNIT_M))
    valid = np.isfinite(mm) & (mm > 0) & (mm <= 65535)
    return np.where(valid, mm, 0).astype(np.uint16)


def depth_mm_to_m(depth_mm: np.ndarray) -> np.ndarray:
    return np.asarray(depth_mm, np.uint16).astype(np.float32) * np.float32(DEPTH_UNIT_M)


def frame_to_msg(frame: CameraFrame, seq: int) -> PayloadFrame_:
    """A :class:`CameraFrame` as a ``PayloadFrame_`` (``pose_world``, ground truth, is not sent)."""
    k = frame.intrinsics
    h, w = k.height, k.width
    rgb = np.asarray(frame.rgb)
    depth = np.asarray(frame.depth)
    if rgb.shape != (h, w, 3) or depth.shape != (h, w):
        raise ValueError(f"camera frame: rgb {rgb.shape} / depth {depth.shape} do not match intrinsics {w}x{h}")
    # no labels (hardware): nothing to segment, so the label image is not sent
    seg = np.asarray(frame.segmentation) if frame.labels and frame.segmentation is not None \
        else np.zeros(0, np.int16)
    if seg.size:
        if seg.shape != (h, w):
            raise ValueError(f"camera frame: segmentation {seg.shape} does not match intrinsics {w}x{h}")
        if seg.min() < -32768 or seg.max() > 32767:
            raise ValueError("camera frame: segmentation label ids do not fit int16")
    return PayloadFrame_(
        stamp=float(frame.time), seq=int(seq) & 0xFFFFFFFF, servo_angle=float(frame.servo_angle),
        dropped=bool(frame.dropped), width=w, height=h, fx=float(k.fx), fy=float(k.fy), cx=float(k.cx),
        cy=float(k.cy), rgb=np.ascontiguousarray(rgb, np.uint8), depth=depth_m_to_mm(depth),
        segmentation=seg.astype(np.int16), labels=list(frame.labels or ()))


def msg_to_frame(msg: PayloadFrame_) -> CameraFrame:
    """A received ``PayloadFrame_`` as a :class:`CameraFrame` (metric float32 depth, no ``pose_world``).

    Without segmentation (hardware) the frame has an all-zero (background) label image and no labels.
    """
    h, w = int(msg.height), int(msg.width)
    rgb, depth, seg = (np.asarray(msg.rgb, np.uint8), np.asarray(msg.depth, np.uint16),
                       np.asarray(msg.segmentation, np.int16))
    if rgb.size != h * w * 3 or depth.size != h * w or seg.size not in (0, h * w):
        raise ValueError(f"{FRAME_TOPIC}: rgb {rgb.size} / depth {depth.size} / segmentation {seg.size} values "
                         f"do not fit a {w}x{h} image")
    labels = tuple(msg.labels)
    return CameraFrame(
        rgb=rgb.reshape(h, w, 3).copy(),  # writable, like a frame from the simulator
        depth=depth_mm_to_m(depth.reshape(h, w)),
        segmentation=seg.reshape(h, w).astype(np.int32) if seg.size else np.zeros((h, w), np.int32),
        labels=labels,
        intrinsics=CameraIntrinsics(w, h, float(msg.fx), float(msg.fy), float(msg.cx), float(msg.cy)),
        servo_angle=float(msg.servo_angle),
        time=float(msg.stamp),
        pose_world=None,
        dropped=bool(msg.dropped),
    )


def servo_state_to_msg(state: ServoState, stamp: float) -> ServoState_:
    return ServoState_(stamp=float(stamp), angle=float(state.angle), velocity=float(state.velocity),
                       target=float(state.target), torque=float(state.torque))


def msg_to_servo_state(msg: ServoState_) -> ServoState:
    return ServoState(angle=float(msg.angle), velocity=float(msg.velocity), target=float(msg.target),
                      torque=float(msg.torque), stamp=float(msg.stamp))


def servo_cmd_msg(angle: float, stamp: float) -> ServoCmd_:
    if not math.isfinite(angle):
        raise ValueError(f"servo command: angle must be finite, got {angle}")
    return ServoCmd_(stamp=float(stamp), angle=float(angle))
