"""The payload over real CycloneDDS on loopback: message types, server/client in separate processes, drivers.

Each DDS peer is its own subprocess (Unitree's SDK allows one domain per process) with a domain id
unique to this test run.
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("unitree_sdk2py")
pytest.importorskip("cyclonedds")

from talk2escape.robot import payload_msgs as pm  # noqa: E402
from talk2escape.robot.interface import CameraFrame, CameraIntrinsics  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PEERS = str(ROOT / "tests" / "payload_peers.py")
PY = sys.executable


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), env.get("PYTHONPATH", "")])
    env.setdefault("MUJOCO_GL", "egl")
    return env


_next_domain = [0]


def unique_domain() -> int:
    """A domain id no other test of this run (nor, very likely, a concurrent run) uses."""
    _next_domain[0] += 1
    return 20 + (os.getpid() * 13 + 31 * _next_domain[0]) % 200


def _frame(h=6, w=8, labels=("", "wall", "door")) -> CameraFrame:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 7.9, (h, w)).astype(np.float32)
    depth[0, 0], depth[0, 1], depth[0, 2], depth[0, 3] = 0.0, np.nan, 70.0, -1.0  # no return / unrepresentable
    return CameraFrame(rgb=rng.integers(0, 256, (h, w, 3), dtype=np.uint8), depth=depth,
                       segmentation=rng.integers(0, max(1, len(labels)), (h, w)).astype(np.int32), labels=tuple(labels),
                       intrinsics=CameraIntrinsics(w, h, 101.5, 99.25, 3.5, 2.5), servo_angle=1.25, time=12.75,
                       pose_world=np.eye(4))


# ---- messages -------------------------------------------------------------------------------------
def test_frame_message_round_trip_and_fast_path_matches_cyclonedds():
    assert pm.FAST_PATH, "the numpy serialiser failed its self-check against cyclonedds' own"
    f = _frame()
    msg = pm.frame_to_msg(f, seq=41)
    data = msg.serialize()
    # the same sample through cyclonedds' own element-by-element machine (lists) gives the same bytes
    as_lists = pm.PayloadFrame_(**{**msg.__dict__, "rgb": msg.rgb.ravel().tolist(), "depth": msg.depth.ravel().tolist(),
                                   "segmentation": msg.segmentation.ravel().tolist()})
    assert as_lists.serialize() == data
    back = pm.msg_to_frame(pm.PayloadFrame_.deserialize(data))
    assert back.rgb.shape == (6, 8, 3) and np.array_equal(back.rgb, f.rgb) and back.rgb.flags.writeable
    assert np.array_equal(back.segmentation, f.segmentation) and back.labels == f.labels
    assert back.depth.dtype == np.float32
    assert back.depth[0, :4].tolist() == [0.0, 0.0, 0.0, 0.0]  # no return, NaN, > 65.535 m, negative -> 0
    ok = np.isfinite(f.depth) & (f.depth > 0) & (f.depth < 65)
    assert np.abs(back.depth[ok] - f.depth[ok]).max() <= 0.0005 + 1e-6  # millimetre quantisation
    assert (back.intrinsics.fx, back.intrinsics.fy, back.intrinsics.cx, back.intrinsics.cy) == (101.5, 99.25, 3.5, 2.5)
    assert (back.time, back.servo_angle, back.pose_world, back.dropped) == (12.75, 1.25, None, False)
    assert msg.seq == 41


def test_frame_without_labels_sends_no_segmentation_and_bad_sizes_are_named():
    f = _frame(labels=())
    msg = pm.frame_to_msg(f, 0)
    assert msg.segmentation.size == 0 and msg.labels == []
    back = pm.msg_to_frame(pm.PayloadFrame_.deserialize(msg.serialize()))
    assert back.labels == () and back.segmentation.shape == (6, 8) and not back.segmentation.any()
    bad = pm.PayloadFrame_.deserialize(msg.serialize())
    bad.width = 9
    with pytest.raises(ValueError, match="rt/t2e/payload/frame"):
        pm.msg_to_frame(bad)


# ---- server and client over DDS ----------------------------------------------------------------
def _expect_line(proc: subprocess.Popen, want: str, timeout: float = 100.0, prefix: bool = False) -> str:
    """Read one line of ``proc``'s stdout within ``timeout`` s; kill it and show its stderr otherwise."""
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    line = proc.stdout.readline() if ready else "(nothing within %g s)" % timeout
    if not (line.startswith(want) if prefix else line.strip() == want):
        proc.kill()
        raise AssertionError(f"peer did not say {want!r}: {line!r} {proc.stderr.read()[-3000:]}")
    return line


def _start_server(role: str, domain: int, record: Path) -> subprocess.Popen:
    proc = subprocess.Popen([PY, PEERS, role, str(domain), str(record)], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _expect_line(proc, "ready")  # the peer prints "ready" once it publishes
    return proc


def _serve_and_query(role: str, tmp_path: Path) -> tuple[dict, dict, dict]:
    """Server peer ``role`` and the client peer on one fresh domain: (client result, server stats, renders)."""
    domain = unique_domain()
    record = tmp_path / "server_frames.jsonl"
    server = _start_server(role, domain, record)
    try:
        out = tmp_path / "client.json"
        client = subprocess.run([PY, PEERS, "client", str(domain), str(out)], env=_env(), capture_output=True,
                                text=True, timeout=120)
        assert client.returncode == 0, client.stderr[-3000:]
    finally:
        server.terminate()
        try:
            stdout, stderr = server.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            stdout, stderr = server.communicate()
            raise AssertionError(f"the {role} peer did not stop on SIGTERM: {stderr[-3000:]}") from None
    assert server.returncode == 0, stderr[-3000:]
    stats = json.loads(stdout.strip().splitlines()[-1])["stats"]
    rendered = {r["stamp"]: r for r in map(json.loads, record.read_text().splitlines())}
    return json.loads(out.read_text()), stats, rendered


def _check_servo_and_frames(c: dict, stats: dict, rendered: dict) -> None:
    try:
        _check_servo_and_frames_(c, stats, rendered)
    except AssertionError as e:  # say what the peers saw, not only which comparison failed
        raise AssertionError(f"{e}\nclient: {json.dumps(c)[:3000]}\nserver stats: {stats}") from None


def _check_servo_and_frames_(c: dict, stats: dict, rendered: dict) -> None:
    # the servo was at 0, was commanded to 90 deg over DDS, and the measured angle arrived there
    assert abs(c["first_angle"]) < math.radians(2)
    assert abs(c["final"]["angle"] - math.pi / 2) < math.radians(1.0)
    assert abs(c["final"]["target"] - math.pi / 2) < 1e-6
    assert stats["commands_applied"] >= 1 and stats["commands_rejected"] == 0
    assert stats["servo_states_published"] > 20 and stats["frames_published"] >= 3
    # frames: stamped after the servo settled, and equal to what the server grabbed at that stamp
    stamps = [f["stamp"] for f in c["frames"]]
    assert stamps[0] > c["settled_stamp"] and stamps == sorted(set(stamps))
    for f in c["frames"]:
        r = rendered[f["stamp"]]
        assert f["shape"] == r["shape"] and f["rgb_shape"] == r["rgb_shape"]
        assert f["intrinsics"] == pytest.approx(r["intrinsics"], rel=1e-6)  # float32 on the wire
        assert f["depth_median"] == pytest.approx(r["depth_median"], abs=0.001)  # mm quantisation
        assert f["valid"] == r["valid"] > 0
        assert f["rgb_mean"] == pytest.approx(r["rgb_mean"], abs=1e-9)
        assert f["labels"] == r["labels"]
        assert abs(f["servo_angle"] - math.pi / 2) < math.radians(1.0)
    assert "no rt/t2e/payload/frame stamped after" in c["too_new_error"]


def test_sim_payload_served_over_dds(tmp_path):
    c, stats, rendered = _serve_and_query("server", tmp_path)
    _check_servo_and_frames(c, stats, rendered)
    assert c["frames"][0]["shape"] == [240, 320]  # the default RunConfig camera
    assert all(len(f["labels"]) >= 1 for f in c["frames"])  # segmentation and label names travel in sim


def test_hardware_payload_on_an_emulated_servo_served_over_dds(tmp_path):
    """The real DynamixelServo (on a pty-emulated XM430) and HardwarePayload, a stand-in camera, and the
    robot clock from rt/lowstate ticks (published at robot time 7000 s by the server peer)."""
    pytest.importorskip("dynamixel_sdk")
    c, stats, rendered = _serve_and_query("hwserver", tmp_path)
    _check_servo_and_frames(c, stats, rendered)
    f = c["frames"][0]
    assert f["shape"] == [48, 64] and f["labels"] == []  # no segmentation on hardware
    assert f["valid"] == 48 * 64 - 16  # the no-return patch stays 0
    assert 7000.0 < c["settled_stamp"] < 7000.0 + 120 and 7000.0 < f["stamp"] < 7000.0 + 120  # robot clock


def test_wait_ready_without_server_fails_fast_naming_the_topic():
    t0 = time.monotonic()
    r = subprocess.run([PY, PEERS, "wait", str(unique_domain()), "1.0"], env=_env(), capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 3, r.stderr[-2000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["error"].startswith("no rt/t2e/payload/") and "within 1 s" in res["error"]
    assert "t2e payload serve" in res["error"]
    assert 0.9 <= res["elapsed_s"] < 2.0, res
    assert time.monotonic() - t0 < 30


def test_a_stalled_subscriber_does_not_stall_the_server():
    """A subscriber that stops acknowledging (SIGSTOP) while 640x480 frames stream at 10 Hz."""
    domain = unique_domain()
    server = subprocess.Popen([PY, "-m", "talk2escape.bench.payload", str(domain), "640", "480", "10"], env=_env(),
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sub = None
    try:
        _expect_line(server, "ready")
        sub = subprocess.Popen([PY, PEERS, "subscribe", str(domain), "120"], env=_env(), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
        _expect_line(sub, "subscribed")

        def stats() -> dict:
            server.stdin.write("\n")
            server.stdin.flush()
            return json.loads(server.stdout.readline())

        before = stats()
        sub.send_signal(signal.SIGSTOP)
        time.sleep(4.0)
        during = stats()
    finally:
        if sub is not None:
            sub.send_signal(signal.SIGCONT)
            sub.kill()
            sub.wait()
        server.stdin.close()
        server.wait(timeout=30)
    rate = (during["frames_published"] - before["frames_published"]) / (during["monotonic"] - before["monotonic"])
    # 10 Hz asked; a writer blocked on the stalled reader would publish ~nothing (each write failing
    # after 50 ms). The margin is for a loaded CI host, where the frame thread overruns on CPU alone.
    assert rate >= 5.0, (rate, before, during)
    assert during["frame_writes_failed"] == 0 and during["servo_states_published"] > before["servo_states_published"]


# ---- drivers -------------------------------------------------------------------------------------
def test_servo_range_matches_the_simulated_servo():
    from talk2escape.robot.payload_hw import SERVO_RANGE
    from talk2escape.sim.payload import SERVO_RANGE as SIM_RANGE

    assert SERVO_RANGE == SIM_RANGE


def test_dynamixel_driver_on_an_emulated_bus():
    pytest.importorskip("dynamixel_sdk")
    from dynamixel_emulator import EmulatedXM430

    from talk2escape.robot.payload_hw import DynamixelServo, PayloadHardwareError

    emu = EmulatedXM430(servo_id=1, position_ticks=2048)
    emu.table[10] = 0x04  # left in time-based profile mode by some other program
    try:
        servo = DynamixelServo(emu.port, 57600, 1, max_speed_rad_s=5.5)
        # extended-position mode (set with torque off, as the EEPROM requires), profile velocity, torque on
        assert emu.get(11, 1) == 4 and emu.get(64, 1) == 1 and emu.get(10, 1) == 0
        assert emu.get(112, 4) == round(5.5 / (0.229 * 2 * math.pi / 60))
        assert servo.read().angle == pytest.approx(0.0)
        servo.command(math.radians(270))
        assert emu.get(116, 4, signed=True) == 2048 + 3072
        deadline = time.monotonic() + 5
        while abs(servo.read().angle - math.radians(270)) > 1e-3 and time.monotonic() < deadline:
            time.sleep(0.02)
        s = servo.read()
        assert s.angle == pytest.approx(math.radians(270), abs=2 * math.pi / 4096)
        assert s.target == pytest.approx(math.radians(270)) and s.velocity == 0.0
        servo.command(-0.3)  # below the centre: negative ticks offset, signed register reads
        time.sleep(0.1)
        moving = servo.read()
        assert moving.velocity < -1.0 and moving.torque != 0.0
        with pytest.raises(ValueError, match="outside the servo range"):
            servo.command(7.0)
        t0 = time.monotonic()
        with pytest.raises(PayloadHardwareError, match=f"no Dynamixel servo id 3 on {emu.port} at 57600 baud"):
            DynamixelServo(emu.port, 57600, 3)
        assert time.monotonic() - t0 < 1.0  # the SDK's packet timeout, not a hang
        servo.close()
    finally:
        emu.close()


def _serve(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "talk2escape.cli.main", "payload", "serve", "--network", "lo", "--domain-id",
                           str(unique_domain()), *args], env=_env(), capture_output=True, text=True, timeout=timeout)


def test_payload_serve_without_servo_exits_with_a_clear_message(tmp_path):
    r = _serve("--servo-port", str(tmp_path / "ttyUSB9"))
    assert r.returncode != 0
    assert f"cannot open the Dynamixel port {tmp_path / 'ttyUSB9'}" in r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_payload_serve_without_camera_exits_with_a_clear_message():
    pytest.importorskip("dynamixel_sdk")
    from dynamixel_emulator import EmulatedXM430

    emu = EmulatedXM430(servo_id=1)
    try:
        r = _serve("--servo-port", emu.port, "--servo-id", "1")
    finally:
        emu.close()
    assert r.returncode != 0
    assert ("no RealSense camera found" in r.stderr or "pyrealsense2 is not installed" in r.stderr
            or "pyrealsense2 cannot load" in r.stderr), r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert (64, b"\x01") in emu.writes  # it did reach the servo first: the camera is what is missing


def test_payload_serve_serves_until_sigint(tmp_path):
    """`t2e payload serve` end to end: the real CLI, DynamixelServo on an emulated XM430 (own process),
    HardwarePayload and PayloadServer; only the RealSense driver is replaced (FakeRealSense: no device)."""
    pytest.importorskip("dynamixel_sdk")
    import dynamixel_emulator

    emulator, port = dynamixel_emulator.spawn(servo_id=1)
    domain = unique_domain()
    serve = subprocess.Popen([PY, PEERS, "cli", "payload", "serve", "--network", "lo", "--domain-id", str(domain),
                              "--servo-port", port, "--width", "64", "--height", "48", "--clock", "host"],
                             env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready = _expect_line(serve, "payload ready on lo domain", prefix=True)
        out = tmp_path / "client.json"
        client = subprocess.run([PY, PEERS, "client", str(domain), str(out)], env=_env(), capture_output=True,
                                text=True, timeout=120)
        assert client.returncode == 0, client.stderr[-3000:]
        serve.send_signal(signal.SIGINT)
        stdout, stderr = serve.communicate(timeout=30)
    finally:
        if serve.poll() is None:
            serve.kill()
        emulator.stdin.close()
        emulator.wait(10)
    assert serve.returncode == 0, stderr[-3000:]
    assert f"Dynamixel id 1 on {port} (57600 baud), RealSense 64x48@30" in ready
    assert stdout.strip().splitlines()[-1].startswith("payload stopped: ") and "Traceback" not in stderr
    c = json.loads(out.read_text())
    assert abs(c["final"]["angle"] - math.pi / 2) < math.radians(1.0)
    f = c["frames"][0]
    assert f["shape"] == [48, 64] and f["labels"] == [] and f["valid"] == 48 * 64 - 16
    assert f["intrinsics"] == pytest.approx([64, 48, 60.5, 60.25, 31.5, 23.5])
    assert abs(f["servo_angle"] - math.pi / 2) < math.radians(1.0)
    assert f["stamp"] > c["settled_stamp"] > 1e9  # --clock host: the onboard computer's wall clock


def test_payload_serve_names_a_missing_network_interface():
    r = subprocess.run([PY, "-m", "talk2escape.cli.main", "payload", "serve", "--network", "nosuchif0"], env=_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "no network interface 'nosuchif0'" in r.stderr
    assert "Traceback" not in r.stderr
