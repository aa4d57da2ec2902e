"""Two DDS peers for tests/test_payload_dds.py, each its own process (the SDK allows one domain per process).

    python tests/payload_peers.py server DOMAIN RECORD.jsonl   # a MuJoCo SimGo2 behind a PayloadServer
    python tests/payload_peers.py hwserver DOMAIN RECORD.jsonl # the hardware payload on an emulated servo
    python tests/payload_peers.py client DOMAIN OUT.json       # a PayloadClient: servo to 90 deg, grab frames
    python tests/payload_peers.py subscribe DOMAIN SECONDS     # subscribe, then idle (to be suspended)
    python tests/payload_peers.py wait DOMAIN TIMEOUT          # only wait_ready, print the error
    python tests/payload_peers.py cli payload serve ...        # `t2e`, with FakeRealSense for the camera

The server records what it rendered (stamp, depth median, intrinsics, labels) per published frame, so
the test compares the client's frames against the server's own renders, matched by stamp.
"""

from __future__ import annotations

import faulthandler
import json
import math
import signal
import sys
import threading
import time

import numpy as np


def _init(domain: int) -> None:
    from unitree_sdk2py.core.channel import ChannelFactoryInitialize

    ChannelFactoryInitialize(domain, "lo")


def _frame_summary(frame) -> dict:
    valid = frame.depth[frame.depth > 0]
    k = frame.intrinsics
    return {"stamp": frame.time, "shape": list(frame.depth.shape), "rgb_shape": list(frame.rgb.shape),
            "depth_median": float(np.median(valid)) if valid.size else 0.0, "valid": int(valid.size),
            "intrinsics": [k.width, k.height, k.fx, k.fy, k.cx, k.cy], "servo_angle": frame.servo_angle,
            "labels": [frame.labels[i] for i in np.unique(frame.segmentation) if i],
            "rgb_mean": float(frame.rgb.mean()), "dropped": frame.dropped}


class SimPayload:
    """SimGo2's payload ports next to a physics thread: servo calls under the physics lock; a frame is
    rendered from a copy of MjData taken under the lock (on a shallow twin of the SimGo2 sharing its
    model), so rendering never holds the lock. (`t2e sim serve` renders in a child process instead.)"""

    def __init__(self, sim, lock: threading.Lock):
        import copy

        import mujoco

        self.sim, self.lock, self._mujoco = sim, lock, mujoco
        self._twin = copy.copy(sim)
        self._twin.data = mujoco.MjData(sim.model)
        self._twin._renderer = None  # its own renderer, made in the thread that grabs frames

    def command_servo(self, angle: float) -> None:
        with self.lock:
            self.sim.command_servo(angle)

    def read_servo(self):
        with self.lock:
            return self.sim.read_servo()

    def grab_frame(self):
        with self.lock:
            self._mujoco.mj_copyData(self._twin.data, self.sim.model, self.sim.data)
        return self._twin.grab_frame()


def server(domain: int, record_path: str) -> None:
    from talk2escape.robot.payload_dds import PayloadServer
    from talk2escape.sim.robot import SimGo2

    _init(domain)
    sim = SimGo2()  # default RunConfig: standing start, holding its stand (no controller needed)
    lock = threading.Lock()
    record = open(record_path, "w")

    class Recording(SimPayload):
        def grab_frame(self):
            frame = super().grab_frame()
            record.write(json.dumps(_frame_summary(frame)) + "\n")
            record.flush()
            return frame

    stop = threading.Event()

    def physics() -> None:  # paced to real time so the servo moves at its real speed
        t0, steps = time.monotonic(), 0
        while not stop.is_set():
            target = int((time.monotonic() - t0) / sim.dt)
            with lock:
                for _ in range(min(target - steps, 50)):
                    sim.step()
                    steps += 1
            stop.wait(0.005)

    threading.Thread(target=physics, daemon=True).start()
    srv = PayloadServer(Recording(sim, lock), clock=lambda: sim.time, frame_rate_hz=10, servo_rate_hz=100).start()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    print("ready", flush=True)
    faulthandler.cancel_dump_traceback_later()
    while not stop.is_set():
        stop.wait(0.1)
    srv.stop()
    print(json.dumps({"stats": srv.stats.__dict__}), flush=True)


class FakeRealSense:
    """Stands in for RealSenseCamera (no device here): a fixed scene, depth in metres, colour intrinsics."""

    def __init__(self, width: int = 64, height: int = 48, fps: int = 30, serial=None, **_):
        from talk2escape.robot.interface import CameraIntrinsics

        self.intrinsics = CameraIntrinsics(width, height, 60.5, 60.25, 31.5, 23.5)
        yy, xx = np.mgrid[0:height, 0:width]
        self.depth = (1.0 + 0.01 * xx + 0.02 * yy).astype(np.float32)  # 1.0 .. 2.57 m
        self.depth[:4, :4] = 0.0  # a patch with no return
        self.rgb = np.stack([xx * 3, yy * 5, xx + yy], -1).astype(np.uint8)

    def grab(self):
        time.sleep(0.01)
        return self.rgb.copy(), self.depth.copy()

    def close(self) -> None:
        pass


def hwserver(domain: int, record_path: str) -> None:
    """HardwarePayload (a Dynamixel emulated on a pty + FakeRealSense) stamped by LowStateClock, behind a
    PayloadServer; a LowState_ publisher in this process stands in for the robot's motion board."""
    import dynamixel_emulator
    from unitree_sdk2py.core.channel import ChannelPublisher
    from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowState_
    from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowState_

    from talk2escape.robot.payload_dds import LowStateClock, PayloadServer
    from talk2escape.robot.payload_hw import DynamixelServo, HardwarePayload

    emulator, port = dynamixel_emulator.spawn(servo_id=1)  # before DDS starts its threads
    _init(domain)
    stop = threading.Event()
    pub = ChannelPublisher("rt/lowstate", LowState_)
    pub.Init()

    def motion_board() -> None:  # rt/lowstate at 100 Hz, tick in ms from 7,000,000 (robot time 7000 s)
        msg, t0 = unitree_go_msg_dds__LowState_(), time.monotonic()
        while not stop.is_set():
            msg.tick = 7_000_000 + int((time.monotonic() - t0) * 1000)
            pub.Write(msg)
            stop.wait(0.01)

    board = threading.Thread(target=motion_board, daemon=True)
    board.start()
    record = open(record_path, "w")

    class Recording(HardwarePayload):
        def grab_frame(self):
            frame = super().grab_frame()
            record.write(json.dumps(_frame_summary(frame)) + "\n")
            record.flush()
            return frame

    try:  # whatever happens, stop the publisher thread before the interpreter tears DDS down
        clock = LowStateClock(tick_s=0.001)
        payload = Recording(DynamixelServo(port, 57600, 1), FakeRealSense(), clock)
        srv = PayloadServer(payload, clock, frame_rate_hz=10, servo_rate_hz=100).start()
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, lambda *_: stop.set())
        print("ready", flush=True)
        faulthandler.cancel_dump_traceback_later()
        while not stop.is_set():
            stop.wait(0.1)
        srv.stop()
        payload.close()
        print(json.dumps({"stats": srv.stats.__dict__}), flush=True)
    finally:
        stop.set()
        board.join(2.0)
        emulator.stdin.close()
        emulator.wait(10)


def client(domain: int, out_path: str) -> None:
    from talk2escape.robot.payload_dds import PayloadClient

    _init(domain)
    c = PayloadClient(timeout_s=5.0)
    t0 = time.monotonic()
    c.wait_ready(timeout=30.0)
    ready_s = time.monotonic() - t0
    first = c.read_servo()
    c.command_servo(math.pi / 2)
    trace = []
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        s = c.read_servo()
        trace.append(s.angle)
        if abs(s.angle - math.pi / 2) < math.radians(1.0) and abs(s.velocity) < 0.05:
            break
        time.sleep(0.02)
    settled_stamp = c.latest_servo_stamp()
    frame = c.grab_frame(newer_than=settled_stamp)
    frames = [_frame_summary(frame)]
    for _ in range(2):
        frame = c.grab_frame(newer_than=frame.time)
        frames.append(_frame_summary(frame))
    try:
        c.grab_frame(newer_than=1e9, timeout=0.5)
        too_new = "no error"
    except TimeoutError as e:
        too_new = str(e)
    json.dump({"ready_s": ready_s, "first_angle": first.angle, "final": c.read_servo().__dict__,
               "settled_stamp": settled_stamp, "trace_len": len(trace), "frames": frames,
               "too_new_error": too_new, "frames_received": c.frames_received}, open(out_path, "w"))


def subscribe(domain: int, seconds: str) -> None:
    """Subscribe to the frames, say so, then idle (the test suspends this process: a stalled subscriber)."""
    from talk2escape.robot.payload_dds import PayloadClient

    _init(domain)
    c = PayloadClient(timeout_s=10.0)
    c.wait_ready(timeout=30.0)
    print("subscribed", flush=True)
    faulthandler.cancel_dump_traceback_later()
    time.sleep(float(seconds))


def wait(domain: int, timeout: float) -> None:
    from talk2escape.robot.payload_dds import PayloadClient

    _init(domain)
    c = PayloadClient(timeout_s=timeout)
    t0 = time.monotonic()
    try:
        c.wait_ready()
    except TimeoutError as e:
        print(json.dumps({"error": str(e), "elapsed_s": time.monotonic() - t0}))
        sys.exit(3)
    print(json.dumps({"error": None, "elapsed_s": time.monotonic() - t0}))


def cli(args: list[str]) -> None:
    """The real `t2e` command line with FakeRealSense in place of the RealSense driver (no device here)."""
    from talk2escape.cli.main import app
    from talk2escape.robot import payload_hw

    payload_hw.RealSenseCamera = FakeRealSense
    app(args)


if __name__ == "__main__":
    # a peer stuck before it is ready (or a client stuck anywhere) prints every thread's stack and exits
    faulthandler.dump_traceback_later(90, exit=True)
    if sys.argv[1] == "cli":
        faulthandler.cancel_dump_traceback_later()
        cli(sys.argv[2:])
        sys.exit(0)
    role, domain, arg = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    {"server": server, "hwserver": hwserver, "client": client, "subscribe": subscribe,
     "wait": lambda d, a: wait(d, float(a))}[role](domain, arg)
