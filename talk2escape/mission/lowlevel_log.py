"""The 500 Hz part of a deployment's log: every LowState as received, every LowCmd as sent, the estimate.

The low-level controller runs in a process of its own (mission/deploy_controller.py) at the robot's rate; it
cannot afford to encode a message per tick. It fills a :class:`LowLevelBuffer` (array appends, a few
microseconds a tick) and hands over one batch a tenth of a second through a queue; the navigation process
writes each batch into the run's ``log.mcap`` as one message per topic:

=========================  =====================================================================================
topic                      fields (one row per sample; ``t`` on the run's clock, below)
=========================  =====================================================================================
``/lowlevel/lowstate``     ``t``, ``tick``, ``q`` (12), ``dq`` (12), ``tau_est`` (12), ``imu_quat`` (w x y z),
                           ``imu_gyro`` (3), ``imu_accel`` (3), ``foot_force`` (4)
``/lowlevel/lowcmd``       ``t`` (when it was written to DDS), ``q``, ``dq``, ``kp``, ``kd``, ``tau`` (12 each)
``/lowlevel/estimate``     ``t``, ``pos`` (3), ``vel`` (3, world frame), ``rpy`` (3): the onboard estimator
``/lowlevel/servo``        ``t``, ``angle``, ``target``: the payload servo's measured angle and goal (rad), as
                           read while a plan sweeps it (``t``: the servo state's stamp, the robot's clock)
=========================  =====================================================================================

The clock: the robot's own millisecond tick (``LowState.tick`` / 1000), which the navigation side's poses,
waypoints and dialogue use too. A state's ``t`` is its tick in seconds (``LowState.time``); a command's ``t`` is the tick of the newest state
it answered plus the time since that state arrived. Arrays are little-endian float64 (``tick``: int64),
base64 in the JSON message, with their shape beside them.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

TOPIC_STATE = "/lowlevel/lowstate"
TOPIC_CMD = "/lowlevel/lowcmd"
TOPIC_ESTIMATE = "/lowlevel/estimate"
STATE_FIELDS = {"t": 1, "tick": 1, "q": 12, "dq": 12, "tau_est": 12, "imu_quat": 4, "imu_gyro": 3, "imu_accel": 3,
                "foot_force": 4}
CMD_FIELDS = {"t": 1, "q": 12, "dq": 12, "kp": 12, "kd": 12, "tau": 12}
ESTIMATE_FIELDS = {"t": 1, "pos": 3, "vel": 3, "rpy": 3}
TOPIC_SERVO = "/lowlevel/servo"
SERVO_FIELDS = {"t": 1, "angle": 1, "target": 1}
TOPICS = {TOPIC_STATE: STATE_FIELDS, TOPIC_CMD: CMD_FIELDS, TOPIC_ESTIMATE: ESTIMATE_FIELDS, TOPIC_SERVO: SERVO_FIELDS}
BATCH_SCHEMA = {"type": "object", "title": "talk2escape.LowLevelBatch", "properties": {
    "n": {"type": "integer"},
    "fields": {"type": "object", "description": "name -> {shape, dtype, data: base64 little-endian}"}}}


class _Table:
    """Rows of fixed-width float columns, appended one at a time into preallocated blocks."""

    def __init__(self, fields: dict[str, int], block: int = 256):
        self.fields = fields
        self.width = sum(fields.values())
        self.block = block
        self._rows = np.empty((block, self.width))
        self.n = 0

    def append(self, *columns) -> None:
        if self.n == len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty((self.block, self.width))])
        row = self._rows[self.n]
        i = 0
        for width, value in zip(self.fields.values(), columns):
            row[i:i + width] = value
            i += width
        self.n += 1

    def take(self) -> dict[str, np.ndarray] | None:
        if not self.n:
            return None
        rows, self.n = self._rows[:self.n].copy(), 0
        out, i = {}, 0
        for name, width in self.fields.items():
            col = rows[:, i:i + width]
            out[name] = col[:, 0] if width == 1 else col
            i += width
        out["tick"] = out["tick"].astype(np.int64) if "tick" in out else None
        return {k: v for k, v in out.items() if v is not None}


class LowLevelBuffer:
    """What the controller process fills each tick; :meth:`take` empties it into one batch per topic."""

    def __init__(self):
        self.tables = {topic: _Table(fields) for topic, fields in TOPICS.items()}

    def state(self, s) -> None:
        self.tables[TOPIC_STATE].append(s.time, s.tick, s.q, s.dq, s.tau_est, s.imu_quat, s.imu_gyro,
                                        s.imu_accel, s.foot_force)

    def command(self, t: float, cmd) -> None:
        self.tables[TOPIC_CMD].append(t, cmd.q, cmd.dq, cmd.kp, cmd.kd, cmd.tau)

    def estimate(self, t: float, est) -> None:
        self.tables[TOPIC_ESTIMATE].append(t, est.pos, est.vel, est.rpy)

    def servo(self, t: float, angle: float, target: float) -> None:
        self.tables[TOPIC_SERVO].append(t, angle, target)

    def take(self) -> dict[str, dict[str, np.ndarray]]:
        return {topic: batch for topic, table in self.tables.items() if (batch := table.take()) is not None}


def encode_batch(batch: dict[str, np.ndarray]) -> dict:
    fields = {}
    for name, a in batch.items():
        a = np.ascontiguousarray(a, dtype="<i8" if a.dtype.kind in "iu" else "<f8")
        fields[name] = {"shape": list(a.shape), "dtype": a.dtype.str, "data": base64.b64encode(a.tobytes()).decode()}
    return {"n": int(len(next(iter(batch.values())))), "fields": fields}


def decode_batch(msg: dict) -> dict[str, np.ndarray]:
    return {name: np.frombuffer(base64.b64decode(f["data"]), dtype=f["dtype"]).reshape(f["shape"])
            for name, f in msg["fields"].items()}


def read_lowlevel(path: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """The low-level topics of an MCAP file, each as whole arrays in time order (topics absent: left out)."""
    from mcap.reader import make_reader

    parts: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(topics=list(TOPICS)):
            parts.setdefault(channel.topic, []).append(decode_batch(json.loads(message.data)))
    out = {}
    for topic, batches in parts.items():
        merged = {name: np.concatenate([b[name] for b in batches]) for name in batches[0]}
        order = np.argsort(merged["t"], kind="stable")
        out[topic] = {k: v[order] for k, v in merged.items()}
    return out
