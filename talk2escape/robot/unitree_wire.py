"""Unitree Go2 low-level messages on the wire, as numpy arrays: ``LowState_``, ``LowCmd_`` and their CRC.

Why this exists: Unitree SDK2's Python path builds a ``LowState_`` object of 20 nested motor structs,
serialises it with cyclonedds' pure-Python serialiser and computes the CRC by packing ~300 values
with ``struct``: measured here at 0.4 ms, 0.5 ms and 0.3 ms per message. At 500 Hz on both ends of a
link that is more than one CPU core, so the control loop cannot keep its period. The bytes on the
wire are fixed, though: XCDR1 little-endian of a ``@final`` struct whose fields are all at most 4
bytes wide. This module computes, once, where every field of the two messages sits in those bytes
(``CdrLayout``), and then encodes and decodes a message with a few numpy index operations.

The CRC is Unitree's: the motor board checks ``crc32_core`` over the message laid out as the C
struct (``struct.pack`` format of ``unitree_sdk2py.utils.crc.CRC``), which has different padding
than CDR. We map CDR bytes to C bytes with one gather and call the SDK's own ``crc32_core`` (from
its shared library) on the result. Tests check both byte for byte against the SDK
(``LowState_.serialize()``, ``CRC().Crc(msg)``).

Messages travel as raw CDR samples through cyclonedds' C layer (``ddspy_write``/``ddspy_take``) on
readers and writers of Unitree's own IDL types, so peers that use the SDK classes see ordinary
``LowState_``/``LowCmd_`` samples.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np

# primitive kinds: (numpy dtype, size in bytes)
_PRIM = {"u8": ("<u1", 1), "i8": ("<i1", 1), "u16": ("<u2", 2), "i16": ("<i2", 2), "u32": ("<u4", 4),
         "i32": ("<i4", 4), "f32": ("<f4", 4)}

# A struct is a list of (name, kind, count); kind is a primitive name or another struct.
IMU_STATE = [("quaternion", "f32", 4), ("gyroscope", "f32", 3), ("accelerometer", "f32", 3), ("rpy", "f32", 3),
             ("temperature", "u8", 1)]
MOTOR_STATE = [("mode", "u8", 1), ("q", "f32", 1), ("dq", "f32", 1), ("ddq", "f32", 1), ("tau_est", "f32", 1),
               ("q_raw", "f32", 1), ("dq_raw", "f32", 1), ("ddq_raw", "f32", 1), ("temperature", "u8", 1),
               ("lost", "u32", 1), ("reserve", "u32", 2)]
BMS_STATE = [("version_high", "u8", 1), ("version_low", "u8", 1), ("status", "u8", 1), ("soc", "u8", 1),
             ("current", "i32", 1), ("cycle", "u16", 1), ("bq_ntc", "u8", 2), ("mcu_ntc", "u8", 2),
             ("cell_vol", "u16", 15)]
LOW_STATE = [("head", "u8", 2), ("level_flag", "u8", 1), ("frame_reserve", "u8", 1), ("sn", "u32", 2),
             ("version", "u32", 2), ("bandwidth", "u16", 1), ("imu_state", IMU_STATE, 1),
             ("motor_state", MOTOR_STATE, 20), ("bms_state", BMS_STATE, 1), ("foot_force", "i16", 4),
             ("foot_force_est", "i16", 4), ("tick", "u32", 1), ("wireless_remote", "u8", 40), ("bit_flag", "u8", 1),
             ("adc_reel", "f32", 1), ("temperature_ntc1", "u8", 1), ("temperature_ntc2", "u8", 1),
             ("power_v", "f32", 1), ("power_a", "f32", 1), ("fan_frequency", "u16", 4), ("reserve", "u32", 1),
             ("crc", "u32", 1)]
MOTOR_CMD = [("mode", "u8", 1), ("q", "f32", 1), ("dq", "f32", 1), ("tau", "f32", 1), ("kp", "f32", 1),
             ("kd", "f32", 1), ("reserve", "u32", 3)]
BMS_CMD = [("off", "u8", 1), ("reserve", "u8", 3)]
LOW_CMD = [("head", "u8", 2), ("level_flag", "u8", 1), ("frame_reserve", "u8", 1), ("sn", "u32", 2),
           ("version", "u32", 2), ("bandwidth", "u16", 1), ("motor_cmd", MOTOR_CMD, 20), ("bms_cmd", BMS_CMD, 1),
           ("wireless_remote", "u8", 40), ("led", "u8", 12), ("fan", "u8", 2), ("gpio", "u8", 1),
           ("reserve", "u32", 1), ("crc", "u32", 1)]

CDR_HEADER = bytes([0x00, 0x01, 0x00, 0x00])  # XCDR1, little endian (what cyclonedds writes for these types)
NUM_MOTORS = 20  # slots in the message; the Go2 uses the first 12 (FR, FL, RR, RL x hip, thigh, calf)
LEG_MOTORS = 12

# Motor-board constants from Unitree's examples
HEAD = (0xFE, 0xEF)
LEVEL_FLAG_LOWLEVEL = 0xFF
MOTOR_MODE_SERVO = 0x01  # FOC closed loop: the board applies tau + kp (q - q_meas) + kd (dq - dq_meas)
POS_STOP_F = 2.146e9  # "no position target" sentinel of Unitree's examples
VEL_STOP_F = 16000.0


def _align(off: int, a: int) -> int:
    return (off + a - 1) // a * a


def _struct_align(spec) -> int:
    return max(_PRIM[k][1] if isinstance(k, str) else _struct_align(k) for _, k, _ in spec)


@dataclass(frozen=True)
class Field:
    kind: str
    cdr: np.ndarray  # absolute byte offsets of each element in the CDR data (after the 4-byte header)
    c: np.ndarray  # the same elements' offsets in the C struct the CRC is computed over


class CdrLayout:
    """Byte offsets of every leaf field of a final XCDR1 struct, and of the same struct in C layout.

    Leaves are named with dots (``motor_state.q``); a field inside an array of structs has one offset
    per struct element, in order.
    """

    def __init__(self, spec):
        self.fields: dict[str, Field] = {}
        acc: dict[str, tuple[str, list[int], list[int]]] = {}
        self._cdr_end = self._walk(spec, "", 0, 0, acc)[0]
        self.c_size = _align(self._c_end, _struct_align(spec))
        for name, (kind, cdr, c) in acc.items():
            self.fields[name] = Field(kind, np.array(cdr, np.int64), np.array(c, np.int64))
        self.cdr_size = self._cdr_end
        # gather map C byte -> CDR byte (padding reads a zero appended after the data)
        self._c_from_cdr = np.full(self.c_size, self.cdr_size, np.int64)
        for f in self.fields.values():
            size = _PRIM[f.kind][1]
            for k in range(size):
                self._c_from_cdr[f.c + k] = f.cdr + k

    def _walk(self, spec, prefix, cdr, c, acc):
        for name, kind, count in spec:
            path = prefix + name
            for _ in range(count):
                if isinstance(kind, str):
                    size = _PRIM[kind][1]
                    cdr, c = _align(cdr, size), _align(c, size)
                    entry = acc.setdefault(path, (kind, [], []))
                    entry[1].append(cdr)
                    entry[2].append(c)
                    cdr, c = cdr + size, c + size
                else:
                    a = _struct_align(kind)
                    c = _align(c, a)
                    cdr, c_in = self._walk(kind, path + ".", cdr, c, acc)
                    c = _align(c_in, a)  # C pads a struct to its alignment; CDR does not
        self._c_end = c
        return cdr, c

    def c_bytes(self, cdr_data: np.ndarray) -> np.ndarray:
        """The message as the C struct (what the CRC covers) from its CDR data bytes."""
        padded = np.concatenate([cdr_data[:self.cdr_size], np.zeros(1, np.uint8)])
        return padded[self._c_from_cdr]


class _CrcLib:
    """Unitree's ``crc32_core`` from the SDK's shared library (the routine ``CRC().Crc`` calls)."""

    _fn = None

    @classmethod
    def fn(cls):
        if cls._fn is None:
            from unitree_sdk2py.utils.crc import CRC

            fn = CRC().crc_lib["crc32_core"]  # our own function object: the SDK's keeps its argtypes
            # the words go in as an address (an int): numpy's ``ctypes.data_as`` goes through
            # ``ctypes.cast``, whose result is a reference cycle, 500 of them a second for the collector
            fn.argtypes = (ctypes.c_void_p, ctypes.c_uint32)
            fn.restype = ctypes.c_uint32
            cls._fn = fn
        return cls._fn


def unitree_crc(c_struct: np.ndarray) -> int:
    """CRC of a message in C layout: ``crc32_core`` over its 32-bit words, the CRC word excluded."""
    words = np.ascontiguousarray(c_struct[: (len(c_struct) // 4) * 4]).view("<u4")
    n = len(words) - 1
    return int(_CrcLib.fn()(words.ctypes.data, n))  # ``words`` stays alive through the call


class WireMessage:
    """One message type: a zeroed template, views to set and read fields, the CRC."""

    def __init__(self, spec):
        self.layout = CdrLayout(spec)
        self.size = 4 + self.layout.cdr_size
        # element indices of every field in a typed view of the data bytes
        self._index = {name: f.cdr // _PRIM[f.kind][1] for name, f in self.layout.fields.items()}

    def new(self) -> np.ndarray:
        buf = np.zeros(self.size, np.uint8)
        buf[:4] = np.frombuffer(CDR_HEADER, np.uint8)
        return buf


    def views(self, buf: np.ndarray) -> dict[str, np.ndarray]:
        """Typed views of a buffer's data bytes, one per primitive kind (reuse them for many fields)."""
        data = buf[4:]
        out = {}
        for kind, (dtype, size) in _PRIM.items():
            out[kind] = data[:len(data) - len(data) % size].view(dtype)
        return out

    def set(self, buf: np.ndarray, name: str, values, views: dict | None = None) -> None:
        views = views or self.views(buf)
        views[self.layout.fields[name].kind][self._index[name]] = values

    def get(self, buf: np.ndarray, name: str, views: dict | None = None) -> np.ndarray:
        views = views or self.views(buf)
        return views[self.layout.fields[name].kind][self._index[name]]

    def crc(self, buf: np.ndarray) -> int:
        return unitree_crc(self.layout.c_bytes(buf[4:]))

    def seal(self, buf: np.ndarray) -> None:
        """Set the CRC field (last step before a message is written)."""
        self.set(buf, "crc", self.crc(buf))

    def crc_ok(self, buf: np.ndarray) -> bool:
        return int(self.get(buf, "crc")[0]) == self.crc(buf)

    def from_bytes(self, data: bytes) -> np.ndarray:
        buf = np.frombuffer(data, np.uint8)
        if len(buf) < self.size:
            raise ValueError(f"message of {len(buf)} bytes, expected {self.size}")
        if bytes(buf[:2]) != CDR_HEADER[:2]:
            raise ValueError(f"unsupported CDR encapsulation {bytes(buf[:4]).hex()}")
        return buf[:self.size].copy()


LOW_STATE_WIRE = WireMessage(LOW_STATE)
LOW_CMD_WIRE = WireMessage(LOW_CMD)


# ---- LowCmd: what a controller writes ------------------------------------------------------------
class LowCmdEncoder:
    """Fills one reusable ``LowCmd_`` buffer per tick (the template keeps the header and idle slots)."""

    def __init__(self, active: int = LEG_MOTORS):
        w = LOW_CMD_WIRE
        self.wire = w
        self.buf = encode_lowcmd(np.zeros(active), np.zeros(active), np.zeros(active), np.zeros(active),
                                 np.zeros(active), active)
        self._v = w.views(self.buf)
        self._idx = {n: w._index[f"motor_cmd.{n}"][:active] for n in ("q", "dq", "kp", "kd", "tau")}
        self._crc_idx = w._index["crc"]

    def encode(self, q, dq, kp, kd, tau) -> np.ndarray:
        f32 = self._v["f32"]
        for name, values in (("q", q), ("dq", dq), ("kp", kp), ("kd", kd), ("tau", tau)):
            f32[self._idx[name]] = values
        self._v["u32"][self._crc_idx] = self.wire.crc(self.buf)
        return self.buf


def encode_lowcmd(q, dq, kp, kd, tau, active: int = LEG_MOTORS) -> np.ndarray:
    """A sealed ``LowCmd_`` for the leg motors (Unitree order); the unused slots idle (mode 0, no gains)."""
    w = LOW_CMD_WIRE
    buf = w.new()
    w.set(buf, "head", HEAD)
    w.set(buf, "level_flag", LEVEL_FLAG_LOWLEVEL)
    mode = np.zeros(NUM_MOTORS)
    mode[:active] = MOTOR_MODE_SERVO
    w.set(buf, "motor_cmd.mode", mode)
    for name, values, idle in (("q", q, POS_STOP_F), ("dq", dq, VEL_STOP_F), ("kp", kp, 0.0), ("kd", kd, 0.0),
                               ("tau", tau, 0.0)):
        full = np.full(NUM_MOTORS, idle, np.float32)
        full[:active] = np.asarray(values, np.float32)[:active]
        w.set(buf, f"motor_cmd.{name}", full)
    w.seal(buf)
    return buf


@dataclass
class DecodedLowCmd:
    mode: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    tau: np.ndarray
    head: tuple[int, int]
    level_flag: int
    crc_ok: bool


def decode_lowcmd(buf: np.ndarray) -> DecodedLowCmd:
    w = LOW_CMD_WIRE
    v = w.views(buf)
    g = {n: w.get(buf, f"motor_cmd.{n}", v).astype(float) for n in ("q", "dq", "kp", "kd", "tau")}
    head = w.get(buf, "head", v)
    return DecodedLowCmd(mode=w.get(buf, "motor_cmd.mode", v).astype(int), head=(int(head[0]), int(head[1])),
                         level_flag=int(w.get(buf, "level_flag", v)[0]),
                         crc_ok=int(w.get(buf, "crc", v)[0]) == w.crc(buf), **g)


# ---- LowState: what the robot publishes ----------------------------------------------------------
def quat_to_rpy(q) -> tuple[float, float, float]:
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


@dataclass
class DecodedLowState:
    q: np.ndarray  # (12,) Unitree order
    dq: np.ndarray
    tau_est: np.ndarray
    motor_temperature: np.ndarray  # (12,) deg C
    motor_lost: np.ndarray
    quaternion: np.ndarray  # w x y z
    gyroscope: np.ndarray
    accelerometer: np.ndarray
    foot_force: np.ndarray  # (4,) raw int16 units (N in the simulator)
    tick: int  # ms since the robot booted
    wireless_remote: np.ndarray  # (40,) bytes
    power_v: float
    power_a: float
    bms_soc: int  # battery state of charge, %
    crc_ok: bool


def decode_lowstate(buf: np.ndarray) -> DecodedLowState:
    w = LOW_STATE_WIRE
    v = w.views(buf)
    m = slice(0, LEG_MOTORS)

    def g(name):
        return w.get(buf, name, v)

    return DecodedLowState(
        q=g("motor_state.q")[m].astype(float), dq=g("motor_state.dq")[m].astype(float),
        tau_est=g("motor_state.tau_est")[m].astype(float),
        motor_temperature=g("motor_state.temperature")[m].astype(float),
        motor_lost=g("motor_state.lost")[m].astype(int),
        quaternion=g("imu_state.quaternion").astype(float), gyroscope=g("imu_state.gyroscope").astype(float),
        accelerometer=g("imu_state.accelerometer").astype(float), foot_force=g("foot_force").astype(float),
        tick=int(g("tick")[0]), wireless_remote=g("wireless_remote").copy(), power_v=float(g("power_v")[0]),
        power_a=float(g("power_a")[0]), bms_soc=int(g("bms_state.soc")[0]),
        crc_ok=int(g("crc")[0]) == w.crc(buf))


class LowStateEncoder:
    """Fills one reusable ``LowState_`` buffer per tick (the template keeps constant fields)."""

    def __init__(self):
        w = LOW_STATE_WIRE
        self.wire = w
        self.buf = w.new()
        w.set(self.buf, "head", HEAD)
        w.set(self.buf, "level_flag", LEVEL_FLAG_LOWLEVEL)
        mode = np.zeros(NUM_MOTORS)
        mode[:LEG_MOTORS] = MOTOR_MODE_SERVO
        w.set(self.buf, "motor_state.mode", mode)
        self._full = np.zeros(NUM_MOTORS, np.float32)
        self._v = w.views(self.buf)

    def _field(self, name: str, values) -> None:
        # a method, not a class or closure made per call: each of those is a reference cycle that only
        # the garbage collector frees, and 500 a second made a 90 ms collection every 6 s (longer than
        # the controller's stale-state limit)
        self.wire.set(self.buf, name, values, self._v)

    def _motors(self, name: str, values) -> None:
        """The 12 leg motors' values; the 8 other slots zero."""
        self._full[:LEG_MOTORS] = values
        self._full[LEG_MOTORS:] = 0.0
        self._field(name, self._full)

    def encode(self, *, q, dq, tau_est, quaternion, gyroscope, accelerometer, foot_force, tick: int,
               motor_temperature=None, power_v: float = 28.8, power_a: float = 0.0, bms_soc: int = 100,
               wireless_remote=None, ddq=None) -> np.ndarray:
        self._motors("motor_state.q", q)
        self._motors("motor_state.dq", dq)
        self._motors("motor_state.tau_est", tau_est)
        self._motors("motor_state.q_raw", q)
        self._motors("motor_state.dq_raw", dq)
        if ddq is not None:
            self._motors("motor_state.ddq", ddq)
        if motor_temperature is not None:
            self._motors("motor_state.temperature", np.clip(motor_temperature, 0, 255))
        self._field("imu_state.quaternion", quaternion)
        self._field("imu_state.gyroscope", gyroscope)
        self._field("imu_state.accelerometer", accelerometer)
        self._field("imu_state.rpy", quat_to_rpy(quaternion))
        self._field("foot_force", np.clip(np.round(foot_force), -32768, 32767))
        self._field("foot_force_est", np.clip(np.round(foot_force), -32768, 32767))
        self._field("tick", tick & 0xFFFFFFFF)
        self._field("power_v", power_v)
        self._field("power_a", power_a)
        self._field("bms_state.soc", bms_soc)
        if wireless_remote is not None:
            self._field("wireless_remote", wireless_remote)
        self._field("crc", self.wire.crc(self.buf))
        return self.buf


# ---- the wireless controller's keys (LowState.wireless_remote) -----------------------------------
# Layout of Unitree's xRockerBtnDataStruct: 2 header bytes, then a 16-bit key field (little endian)
# whose bits (from bit 0) are R1 L1 Start Select R2 L2 F1 F2 A B X Y Up Right Down Left, then the sticks.
KEY_BITS = {"R1": 0, "L1": 1, "start": 2, "select": 3, "R2": 4, "L2": 5, "F1": 6, "F2": 7,
            "A": 8, "B": 9, "X": 10, "Y": 11, "up": 12, "right": 13, "down": 14, "left": 15}


def remote_keys(wireless_remote: np.ndarray) -> set[str]:
    keys = int(wireless_remote[2]) | (int(wireless_remote[3]) << 8)
    return {name for name, bit in KEY_BITS.items() if keys >> bit & 1}


def remote_with_keys(*names: str) -> np.ndarray:
    raw = np.zeros(40, np.uint8)
    keys = 0
    for n in names:
        keys |= 1 << KEY_BITS[n]
    raw[2], raw[3] = keys & 0xFF, keys >> 8
    return raw


def estop_pressed(wireless_remote: np.ndarray) -> bool:
    """L2 + B on the Go2's wireless controller: Unitree's own "damping" combination."""
    k = remote_keys(wireless_remote)
    return "L2" in k and "B" in k


# ---- SportModeState: the sport service's estimate ------------------------------------------------
TIME_SPEC = [("sec", "i32", 1), ("nanosec", "u32", 1)]
PATH_POINT = [("t_from_start", "f32", 1), ("x", "f32", 1), ("y", "f32", 1), ("yaw", "f32", 1), ("vx", "f32", 1),
              ("vy", "f32", 1), ("vyaw", "f32", 1)]
SPORT_MODE_STATE = [("stamp", TIME_SPEC, 1), ("error_code", "u32", 1), ("imu_state", IMU_STATE, 1), ("mode", "u8", 1),
                    ("progress", "f32", 1), ("gait_type", "u8", 1), ("foot_raise_height", "f32", 1),
                    ("position", "f32", 3), ("body_height", "f32", 1), ("velocity", "f32", 3), ("yaw_speed", "f32", 1),
                    ("range_obstacle", "f32", 4), ("foot_force", "i16", 4), ("foot_position_body", "f32", 12),
                    ("foot_speed_body", "f32", 12), ("path_point", PATH_POINT, 10)]
SPORT_MODE_STATE_WIRE = WireMessage(SPORT_MODE_STATE)

# SportModeState.mode values of the Go2's sport service
SPORT_MODE = {"idle": 0, "balance_stand": 1, "pose": 2, "locomotion": 3, "lie_down": 5, "joint_lock": 6,
              "damping": 7, "recovery_stand": 8}


def encode_sportmodestate(*, time_s: float, mode: int, gait_type: int, position, velocity, yaw_speed: float,
                          body_height: float, quaternion, gyroscope, accelerometer, foot_force,
                          foot_position_body, foot_speed_body, foot_raise_height: float = 0.08,
                          progress: float = 0.0) -> np.ndarray:
    w = SPORT_MODE_STATE_WIRE
    buf = w.new()
    v = w.views(buf)
    sec = int(math.floor(time_s))
    for name, value in (("stamp.sec", sec), ("stamp.nanosec", int((time_s - sec) * 1e9)), ("mode", mode),
                        ("gait_type", gait_type), ("position", position), ("velocity", velocity),
                        ("yaw_speed", yaw_speed), ("body_height", body_height), ("imu_state.quaternion", quaternion),
                        ("imu_state.gyroscope", gyroscope), ("imu_state.accelerometer", accelerometer),
                        ("imu_state.rpy", quat_to_rpy(quaternion)),
                        ("foot_force", np.clip(np.round(foot_force), -32768, 32767)),
                        ("foot_position_body", np.asarray(foot_position_body).ravel()),
                        ("foot_speed_body", np.asarray(foot_speed_body).ravel()),
                        ("foot_raise_height", foot_raise_height), ("progress", progress)):
        w.set(buf, name, value, v)
    return buf


@dataclass
class DecodedSportModeState:
    time: float
    mode: int
    gait_type: int
    position: np.ndarray
    velocity: np.ndarray
    yaw_speed: float
    body_height: float
    rpy: np.ndarray
    foot_position_body: np.ndarray  # (4, 3)


def decode_sportmodestate(buf: np.ndarray) -> DecodedSportModeState:
    w = SPORT_MODE_STATE_WIRE
    v = w.views(buf)

    def g(name):
        return w.get(buf, name, v)

    return DecodedSportModeState(time=float(g("stamp.sec")[0]) + float(g("stamp.nanosec")[0]) * 1e-9,
                                 mode=int(g("mode")[0]), gait_type=int(g("gait_type")[0]),
                                 position=g("position").astype(float), velocity=g("velocity").astype(float),
                                 yaw_speed=float(g("yaw_speed")[0]), body_height=float(g("body_height")[0]),
                                 rpy=g("imu_state.rpy").astype(float),
                                 foot_position_body=g("foot_position_body").astype(float).reshape(4, 3))
