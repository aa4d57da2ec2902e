"""``t2e bench payload``: what a payload frame costs, and the payload topics on loopback.

- ``serialization``: per frame, CameraFrame -> PayloadFrame_ -> CDR bytes -> PayloadFrame_ -> CameraFrame
  with the numpy fast path, and cyclonedds' own element-by-element serialiser for comparison.
- ``loopback``: a PayloadServer in a subprocess (synthetic camera and servo, stamped with the host's
  wall clock so one machine can measure latency) and a PayloadClient here, both on ``lo``: frames
  received per second against the rate asked for, frame latency (publish stamp to the client's
  callback), and the servo command round trip (command sent to the first servo state whose target
  is the new goal: one servo period plus transport).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np

from talk2escape.robot.interface import CameraFrame, CameraIntrinsics, ServoState


def synthetic_frame(width: int, height: int, stamp: float, angle: float, labels: bool = True) -> CameraFrame:
    rng = np.random.default_rng(int(stamp * 1000) % 2**32)
    names = ("", "floor", "wall", "door") if labels else ()
    return CameraFrame(rgb=rng.integers(0, 256, (height, width, 3), dtype=np.uint8),
                       depth=rng.uniform(0.2, 8.0, (height, width)).astype(np.float32),
                       segmentation=rng.integers(0, 4, (height, width)).astype(np.int32), labels=names,
                       intrinsics=CameraIntrinsics(width, height, 380.0, 380.0, width / 2 - 0.5, height / 2 - 0.5),
                       servo_angle=angle, time=stamp, pose_world=None)


def _ms(samples: list[float]) -> dict:
    a = np.asarray(samples) * 1e3
    return {"p50": round(float(np.percentile(a, 50)), 3), "p99": round(float(np.percentile(a, 99)), 3),
            "max": round(float(a.max()), 3), "n": int(a.size)} if a.size else {"n": 0}


def serialization(sizes=((320, 240), (640, 480)), repeats: int = 20) -> dict:
    from talk2escape.robot import payload_msgs as pm

    out = {"fast_path": pm.FAST_PATH}
    for w, h in sizes:
        frame = synthetic_frame(w, h, 1.0, 0.5)
        t = {"to_msg": [], "serialize": [], "deserialize": [], "to_frame": []}
        for i in range(repeats):
            t0 = time.perf_counter()
            msg = pm.frame_to_msg(frame, i)
            t1 = time.perf_counter()
            data = msg.serialize()
            t2 = time.perf_counter()
            back = pm.PayloadFrame_.deserialize(data)
            t3 = time.perf_counter()
            pm.msg_to_frame(back)
            t4 = time.perf_counter()
            for k, dt in zip(t, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                t[k].append(dt)
        # cyclonedds' own machine: the same sample as lists goes through the element-by-element path
        lists = pm.PayloadFrame_(**{**msg.__dict__, "rgb": msg.rgb.ravel().tolist(),
                                    "depth": msg.depth.ravel().tolist(),
                                    "segmentation": msg.segmentation.ravel().tolist()})
        t0 = time.perf_counter()
        slow = lists.serialize()
        t1 = time.perf_counter()
        assert slow == data, "fast and slow serialisers disagree"
        out[f"{w}x{h}"] = {"bytes": len(data), **{f"{k}_ms": round(float(np.median(v)) * 1e3, 3) for k, v in t.items()},
                           "cyclonedds_list_serialize_ms": round((t1 - t0) * 1e3, 1)}
    return out


# ---- loopback --------------------------------------------------------------------------------------
class _SyntheticPayload:
    def __init__(self, width: int, height: int):
        self.width, self.height, self.goal = width, height, 0.0
        self.frames = [synthetic_frame(width, height, 0.0, 0.0, i % 2 == 0) for i in range(2)]
        self.n = 0

    def command_servo(self, angle: float) -> None:
        self.goal = float(angle)

    def read_servo(self) -> ServoState:
        return ServoState(self.goal, 0.0, self.goal, 0.0)

    def grab_frame(self) -> CameraFrame:
        self.n += 1
        f = self.frames[self.n % 2]
        return CameraFrame(f.rgb, f.depth, f.segmentation, f.labels, f.intrinsics, self.goal, time.time(), None)


def _server_main(domain: int, width: int, height: int, rate: float) -> None:
    from unitree_sdk2py.core.channel import ChannelFactoryInitialize

    from talk2escape.robot.payload_dds import PayloadServer

    ChannelFactoryInitialize(domain, "lo")
    srv = PayloadServer(_SyntheticPayload(width, height), clock=time.time, frame_rate_hz=rate).start()
    print("ready", flush=True)
    for _ in sys.stdin:  # each line asks for the stats so far; end of input stops the server
        print(json.dumps({**srv.stats.__dict__, "monotonic": time.monotonic()}), flush=True)
    srv.stop()
    print(json.dumps({**srv.stats.__dict__, "monotonic": time.monotonic()}), flush=True)


def loopback(domain: int = 231, width: int = 640, height: int = 480, rate: float = 10.0, seconds: float = 8.0) -> dict:
    """Run the server in a subprocess on ``lo`` and measure from here (this process joins ``domain``)."""
    from unitree_sdk2py.core.channel import ChannelFactoryInitialize

    from talk2escape.robot import payload_msgs as pm
    from talk2escape.robot.payload_dds import PayloadClient

    server = subprocess.Popen([sys.executable, "-m", "talk2escape.bench.payload", str(domain), str(width), str(height),
                               str(rate)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=dict(os.environ))
    try:
        if server.stdout.readline().strip() != "ready":
            raise RuntimeError(f"payload bench server did not start: {server.stderr.read()[-2000:]}")
        ChannelFactoryInitialize(domain, "lo")
        latencies: list[float] = []
        seqs: list[int] = []
        lock = threading.Lock()

        class TimedClient(PayloadClient):
            def _on_frame(self, reader):
                before = self._frames_received
                super()._on_frame(reader)
                now = time.time()
                with lock:
                    if self._frames_received > before and self._frame_msg is not None:
                        latencies.append(now - float(self._frame_msg.stamp))
                        seqs.append(int(self._frame_msg.seq))

        client = TimedClient(timeout_s=5.0)
        client.wait_ready(timeout=10.0)
        n0, t0 = client.frames_received, time.monotonic()
        with lock:
            latencies.clear()
            seqs.clear()
        round_trips = []
        goal = 0.0
        while time.monotonic() - t0 < seconds:
            goal = 1.0 if goal != 1.0 else 2.0
            sent = time.perf_counter()
            client.command_servo(goal)
            while time.perf_counter() - sent < 1.0:
                if abs(client.read_servo().target - goal) < 1e-6:
                    round_trips.append(time.perf_counter() - sent)
                    break
                time.sleep(0.0005)
            time.sleep(0.05)
        elapsed = time.monotonic() - t0
        received = client.frames_received - n0
        with lock:
            lat, got = list(latencies), list(seqs)
    finally:
        server.stdin.close()
        server.wait(timeout=30)
    stats = json.loads(server.stdout.read().strip().splitlines()[-1])
    frame_bytes = len(pm.frame_to_msg(synthetic_frame(width, height, 0, 0), 0).serialize())
    return {"width": width, "height": height, "frame_bytes": frame_bytes,
            "rate_asked_hz": rate, "frames_received_hz": round(received / elapsed, 2),
            # frames the server published while we listened that never reached us (gaps in seq)
            "frames_missed": (got[-1] - got[0] + 1 - len(got)) if got else None,
            "frame_latency_ms": _ms(lat), "servo_cmd_round_trip_ms": _ms(round_trips),
            "server": {k: stats[k] for k in ("frames_published", "frame_writes_failed", "frame_overruns",
                                             "servo_states_published", "commands_applied")}}


if __name__ == "__main__":  # the loopback server subprocess
    d, w, h, r = sys.argv[1:5]
    _server_main(int(d), int(w), int(h), float(r))
