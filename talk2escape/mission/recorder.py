"""The run folder: everything needed to read, replay and reproduce one episode.

    config.yaml         the run configuration (reproduce the run from it)
    metrics.json        NE, OSR, SR, SPL, TL, nDTW, steps, MLLM calls, fallbacks, latency, Count, Rate
    transcript.jsonl    one record per reasoning step: prompt (images by reference), answers, trigger,
                        question and hint, waypoint
    views/step_NNN_view_HHH.png    the gridded images the model saw
    sheets/step_NNN.png            four-view contact sheet per reasoning step
    map.png             top-down map: reference path, ground-truth and estimated trajectories,
                        waypoints, where triggers fired (a field run: the estimate, waypoints
                        and triggers on a metric grid of the start frame)
    trajectory.npz      t, x, y, yaw of ground truth (simulation only) and estimate
    log.mcap            Foxglove-readable log on one clock: /pose/estimate (and /pose/ground_truth in
                        simulation), /camera/view_HHH, /dialogue (triggers, questions, answers), /monitor
                        (the trigger's state each step), /waypoint; a deployment adds the 500 Hz
                        /lowlevel/lowstate, /lowlevel/lowcmd and /lowlevel/estimate (mission/lowlevel_log.py)
    mllm_cache.sqlite   every answer used (``--mllm replay`` re-runs the folder with zero calls)
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import threading
from pathlib import Path

import cv2
import numpy as np
from mcap.writer import Writer

from talk2escape.config import RunConfig
from talk2escape.mission.lowlevel_log import BATCH_SCHEMA, encode_batch
from talk2escape.perception.prompt_views import grid_view_png
from talk2escape.sim.views import contact_sheet

_SCHEMAS = {
    "talk2escape.LowLevelBatch": BATCH_SCHEMA,
    "talk2escape.Record": {"type": "object", "title": "a JSON record (monitor state, waypoint)"},
    "foxglove.PoseInFrame": {
        "type": "object",
        "properties": {
            "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "frame_id": {"type": "string"},
            "pose": {"type": "object", "properties": {
                "position": {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}},
                "orientation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}}},
        },
    },
    "foxglove.CompressedImage": {
        "type": "object",
        "properties": {
            "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "frame_id": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"},
            "format": {"type": "string"},
        },
    },
    "foxglove.Log": {
        "type": "object",
        "properties": {
            "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "level": {"type": "integer"},
            "message": {"type": "string"},
            "name": {"type": "string"},
        },
    },
}


def _stamp(t: float) -> dict:
    sec = int(math.floor(t))
    return {"sec": sec, "nsec": int(round((t - sec) * 1e9)) % 1_000_000_000}


class McapLog:
    """A small JSON-encoded MCAP writer with Foxglove schemas."""

    def __init__(self, path: Path):
        # one writer, two threads in a deployment: the loop's and the one that drains the controller's batches
        self._lock = threading.Lock()
        self._f = open(path, "wb")
        self._w = Writer(self._f)
        self._w.start(profile="", library="talk2escape")
        self._schema_ids = {name: self._w.register_schema(name=name, encoding="jsonschema",
                                                          data=json.dumps(s).encode()) for name, s in _SCHEMAS.items()}
        self._channels: dict[str, int] = {}
        self._seq = 0

    def _channel(self, topic: str, schema: str) -> int:
        if topic not in self._channels:
            self._channels[topic] = self._w.register_channel(topic=topic, message_encoding="json",
                                                             schema_id=self._schema_ids[schema])
        return self._channels[topic]

    def write(self, topic: str, schema: str, t: float, msg: dict) -> None:
        ns = int(round(t * 1e9))
        data = json.dumps(msg, default=_json_default).encode()
        with self._lock:
            if self._f is None:
                return  # closed (a signal ended the run while a writer thread was still draining)
            self._seq += 1
            self._w.add_message(channel_id=self._channel(topic, schema), log_time=max(ns, 0), publish_time=max(ns, 0),
                                data=data, sequence=self._seq)

    def lowlevel(self, topic: str, batch: dict) -> None:
        """One batch of 500 Hz samples (mission/lowlevel_log.py), stamped with its first sample's time."""
        self.write(topic, "talk2escape.LowLevelBatch", float(batch["t"][0]), encode_batch(batch))

    def pose(self, topic: str, t: float, x: float, y: float, yaw: float) -> None:
        self.write(topic, "foxglove.PoseInFrame", t, {
            "timestamp": _stamp(t), "frame_id": "world",
            "pose": {"position": {"x": x, "y": y, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}}})

    def image(self, topic: str, t: float, png: bytes) -> None:
        self.write(topic, "foxglove.CompressedImage", t, {
            "timestamp": _stamp(t), "frame_id": "camera", "data": base64.b64encode(png).decode(), "format": "png"})

    def log(self, t: float, message: str, level: int = 2) -> None:
        self.write("/dialogue", "foxglove.Log", t, {"timestamp": _stamp(t), "level": level, "message": message,
                                                     "name": "talk2escape"})

    def close(self) -> None:
        with self._lock:
            if self._f is not None:
                self._w.finish()
                self._f.close()
                self._f = None


class RunRecorder:
    def __init__(self, run_dir: Path, cfg: RunConfig):
        self.dir = run_dir
        self.dir.mkdir(parents=True, exist_ok=True)
        (self.dir / "views").mkdir(exist_ok=True)
        (self.dir / "sheets").mkdir(exist_ok=True)
        cfg.save(self.dir)
        self._transcript = open(self.dir / "transcript.jsonl", "w")
        self.mcap = McapLog(self.dir / "log.mcap")
        self._image_refs: dict[str, str] = {}

    def start(self, title: str) -> None:
        """The first line of the log: what this run is (``episode 3: Walk to ...`` or the instruction)."""
        self.mcap.log(0.0, title)

    def log_pose(self, t: float, estimate: np.ndarray, ground_truth: np.ndarray | None = None) -> None:
        if ground_truth is not None:
            self.mcap.pose("/pose/ground_truth", t, float(ground_truth[0]), float(ground_truth[1]),
                           float(ground_truth[2]))
        self.mcap.pose("/pose/estimate", t, float(estimate[0]), float(estimate[1]), float(estimate[2]))

    def view_paths(self, step: int) -> list[str]:
        return [str(self.dir / "views" / f"step_{step:03d}_view_{h:03d}.png") for h in (0, 90, 180, 270)]

    def save_views(self, step: int, views) -> None:
        for v in views:
            png = grid_view_png(v.rgb)
            path = self.dir / "views" / f"step_{step:03d}_view_{v.heading_deg:03d}.png"
            path.write_bytes(png)
            self._image_refs[hashlib.sha256(png).hexdigest()] = str(path.relative_to(self.dir))
            self.mcap.image(f"/camera/view_{v.heading_deg:03d}", v.time, png)
        sheet = contact_sheet(views)
        cv2.imwrite(str(self.dir / "sheets" / f"step_{step:03d}.png"), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))

    def prompt_record(self, step: int, prompt) -> dict:
        """The prompt with its images replaced by the paths of the saved view files."""
        return prompt.to_record(lambda im: self._image_refs.get(im.sha256, f"sha256:{im.sha256}"))

    def transcript(self, record: dict) -> None:
        self._transcript.write(json.dumps(record, default=_json_default) + "\n")
        self._transcript.flush()
        t = float(record.get("time", 0.0))
        ex = record.get("exchange")
        trig = record.get("trigger") or {}
        if trig.get("fire"):
            self.mcap.log(t, f"trigger {trig.get('kind')}: {trig.get('reason')}")
        if trig:
            self.mcap.write("/monitor", "talk2escape.Record", t, trig)
        if record.get("waypoint") is not None:
            self.mcap.write("/waypoint", "talk2escape.Record", t, {"step": record.get("step"),
                                                                   "waypoint": record["waypoint"]})
        if ex:
            self.mcap.log(t, f"Q: {ex['question']}  A: {ex['hint']}")
        if record.get("answer"):
            self.mcap.log(t, f"answer: {json.dumps(record['answer'])}")

    def finish(self, metrics: dict, estimate: np.ndarray, waypoints, triggers,
               ground_truth: np.ndarray | None = None, world=None, episode=None) -> None:
        """Write metrics, trajectories and the map, and close the logs.

        ``estimate`` and ``ground_truth`` are (N, 4) rows of t, x, y, yaw in the map frame. Without
        ground truth (the field) trajectory.npz holds the estimate only; without a world and episode
        the map shows the estimated trajectory, waypoints and triggers on a metric grid.
        """
        (self.dir / "metrics.json").write_text(json.dumps(metrics, indent=2, default=_json_default))
        arrays = {"estimate": estimate, "waypoints": np.array(waypoints), "triggers": np.array(triggers)}
        if ground_truth is not None:
            arrays = {"ground_truth": ground_truth, **arrays}
        np.savez(self.dir / "trajectory.npz", **arrays)
        self._transcript.close()
        self.mcap.close()
        if world is not None and episode is not None:
            self.draw_map(episode, ground_truth, estimate, waypoints, triggers, world)
        else:
            self.draw_estimate_map(estimate, waypoints, triggers)

    def draw_map(self, episode, gt, est, waypoints, triggers, world) -> None:
        """The simulator's map: the house, the episode, ground truth and the estimate."""
        from talk2escape.sim.worlds.topdown import draw_map

        scale, pad = 60.0, 40
        img = draw_map(world.layout, episode, scale=scale,
                       trajectory=gt[:, 1:3] if gt is not None and len(gt) else None)
        h = img.shape[0]

        def px(x, y):
            return int(round(pad + x * scale)), int(round(h - 30 - pad - y * scale))

        _draw_tracks(img, px, est, waypoints, triggers)
        _legend(img, [("reference", (200, 90, 20)), ("ground truth", (160, 40, 160)), ("estimate", (0, 160, 255)),
                      ("waypoint", (120, 60, 0)), ("trigger", (0, 0, 255))])
        cv2.imwrite(str(self.dir / "map.png"), img)

    def draw_estimate_map(self, est, waypoints, triggers, scale: float = 60.0) -> None:
        """The field's map: no house, no truth; the estimate on a 1 m grid of the map frame."""
        pts = [np.zeros((1, 2))]  # the start frame's origin is always on the map
        if len(est):
            pts.append(np.asarray(est)[:, 1:3])
        for extra in (waypoints, triggers):
            if len(extra):
                pts.append(np.asarray(extra, float).reshape(-1, 2))
        allp = np.vstack(pts)
        lo, hi = np.floor(allp.min(axis=0)) - 1.0, np.ceil(allp.max(axis=0)) + 1.0
        pad, top = 20, 90  # the legend sits above the grid
        w = int((hi[0] - lo[0]) * scale) + 2 * pad
        h = int((hi[1] - lo[1]) * scale) + 2 * pad + top
        img = np.full((h, w, 3), 255, np.uint8)

        def px(x, y):
            return int(round(pad + (x - lo[0]) * scale)), int(round(h - pad - (y - lo[1]) * scale))

        for gx in np.arange(lo[0], hi[0] + 0.5):
            cv2.line(img, px(gx, lo[1]), px(gx, hi[1]), (225, 225, 225), 1)
        for gy in np.arange(lo[1], hi[1] + 0.5):
            cv2.line(img, px(lo[0], gy), px(hi[0], gy), (225, 225, 225), 1)
        cv2.line(img, px(0, 0), px(0.5, 0), (0, 0, 200), 2)  # the start frame's axes: x red, y green
        cv2.line(img, px(0, 0), px(0, 0.5), (0, 160, 0), 2)
        _draw_tracks(img, px, est, waypoints, triggers, thickness=2)
        _legend(img, [("estimate", (0, 160, 255)), ("waypoint", (120, 60, 0)), ("trigger", (0, 0, 255)),
                      ("start frame x/y, 1 m grid", (0, 0, 200))])
        cv2.imwrite(str(self.dir / "map.png"), img)


def _draw_tracks(img, px, est, waypoints, triggers, thickness: int = 1) -> None:
    if est is not None and len(est):
        pts = np.array([px(*p) for p in np.asarray(est)[:, 1:3]], np.int32)
        cv2.polylines(img, [pts], False, (0, 160, 255), thickness, cv2.LINE_AA)  # estimate: orange
    for w in waypoints:
        cv2.drawMarker(img, px(*w), (120, 60, 0), cv2.MARKER_DIAMOND, 10, 2)
    for tp in triggers:
        cv2.drawMarker(img, px(*tp), (0, 0, 255), cv2.MARKER_STAR, 18, 2)


def _legend(img, entries) -> None:
    for i, (name, col) in enumerate(entries):
        y = 16 + 16 * i
        cv2.line(img, (8, y - 4), (28, y - 4), col, 3)
        cv2.putText(img, name, (34, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
