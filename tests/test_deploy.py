"""`t2e deploy` against `t2e sim serve`: real CycloneDDS on loopback, a unique domain per bridge.

What the deployment claims is checked against the bridge's ground truth (its sim-only topic) and its
own counters (what reached the motors)."""
from __future__ import annotations

import json
import math
import subprocess
import time

import numpy as np
import pytest

from dds_peers import PY, ROOT, Bridge, env, read_truth, start_truth, unique_domain

pytest.importorskip("unitree_sdk2py")

# this machine has two cores for the bridge's physics and renderer, the controller and the navigation:
# camera frames at 2 Hz (captures wait for them), leg odometry (no ICP) and gentle speeds keep it real time.
# A shared CI machine still misses 500 Hz deadlines by tens of ms now and then, even under SCHED_FIFO, and a
# late answer is held on the motors as a real robot would: the physics then waits for it (lockstep, at most
# 0.1 s a step), so these tests judge the deployment's logic, not the machine's scheduling (the timing is
# `t2e bench bridge`'s to measure)
BRIDGE_ARGS = ("--set", "bridge.frame_rate_hz=2", "--set", "bridge.lockstep_wait_s=0.1")
DEPLOY_ARGS = ("--trigger", "repeat", "--mllm", "offline", "--set", "navigation.depth_odometry=false",
               "--set", "tracker.max_vx=0.4", "--set", "tracker.max_wz=0.6", "--set", "navigation.step_timeout_s=30")
INSTRUCTION = "Walk forward to the table and stop."


def deploy(domain, out, *args, timeout=420, wait=True):  # lockstep slows a loaded machine down
    cmd = [PY, "-m", "talk2escape.cli.main", "deploy", "--network", "lo", "--domain-id", str(domain),
           "--instruction", INSTRUCTION, "--out", str(out), "--json", *DEPLOY_ARGS, *args]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                         env=env(), cwd=ROOT)
    if not wait:
        return p
    out_s, err_s = p.communicate(timeout=timeout)
    return p.returncode, out_s, err_s


@pytest.mark.parametrize("mode", ["lowlevel", "sport"])
def test_deploy_runs_a_short_episode_and_walks_to_its_waypoints(tmp_path, mode):
    bridge = Bridge(unique_domain(), *BRIDGE_ARGS)
    truth_file = tmp_path / "truth.jsonl"
    rec = start_truth(bridge.domain, truth_file, 200.0)
    try:
        rc, out, err = deploy(bridge.domain, tmp_path / "run", "--max-steps", "3", "--mode", mode)
    finally:
        rec.kill()
        rec.wait()
        summary = bridge.stop()
    assert rc == 0, err[-3000:]
    res = json.loads(out)
    assert res["exit_reason"] in ("max_steps", "stop_called") and res["steps"] >= 1
    run = tmp_path / "run"
    for name in ("config.yaml", "metrics.json", "transcript.jsonl", "map.png", "trajectory.npz", "log.mcap"):
        assert (run / name).exists(), name
    assert len(list((run / "views").glob("*.png"))) >= 4
    # each view was taken with the servo at its heading (the camera streams at 2 Hz: the newest frame when the
    # servo settles is often one taken on the way there)
    for line in (run / "transcript.jsonl").read_text().splitlines():
        for v in json.loads(line)["views"]:
            assert abs(math.remainder(math.radians(v["servo_deg"] - v["heading_deg"]), math.tau)) < math.radians(3.5), v
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["exit_reason"] == res["exit_reason"] and metrics["safety_stop"] is False
    assert [c["name"] for c in metrics["preflight"]][:2] == ["rt/lowstate", "imu"]
    assert "ground_truth" not in np.load(run / "trajectory.npz").files  # the field has no ground truth
    if mode == "lowlevel":  # our MPC drove the motors over rt/lowcmd, after the sport service was released
        assert summary["lowcmd_applied"] > 1000 and summary["crc_dropped"] == 0
        assert summary["rpc_calls"].get("ReleaseMode", 0) >= 1
    else:  # the Go2's own sport service walked, commanded by SportClient.Move; it lay down at the end
        assert summary["lowcmd_received"] == 0 and summary["rpc_calls"].get("Move", 0) > 10
        assert summary["rpc_calls"].get("StandDown", 0) == 1
    # the bridge's ground truth: the robot walked to the waypoints it chose and never fell
    truth = read_truth(truth_file)
    T = np.array([[s["t"], s["pos"][0], s["pos"][1], s["rpy"][2]] for s in truth])
    assert min(s["pos"][2] for s in truth if s["t"] > T[0, 0] + 1) > 0.05
    est = np.load(run / "trajectory.npz")["estimate"]
    i0 = int(np.argmin(abs(T[:, 0] - est[0, 0])))  # the map frame is the pose at the loop's start
    x0, y0, th0 = T[i0, 1:4]
    c, s = math.cos(-th0), math.sin(-th0)
    steps = [json.loads(line) for line in (run / "transcript.jsonl").read_text().splitlines()]
    arrived = [st for st in steps if st.get("waypoint") and st["waypoint"]["status"] == "arrived"]
    assert arrived, "no waypoint was reached"
    walked = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(T[:, 1:3], axis=0).T))])
    for st in arrived:
        i = int(np.argmin(abs(T[:, 0] - st["time"])))
        d = T[i, 1:3] - (x0, y0)
        at = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        err_m = float(np.linalg.norm(at - np.array(st["waypoint"]["world_xy"])))
        # the tracker's arrival radius, plus leg-odometry drift: 2.3 % of the distance walked in
        # `t2e bench odometry` (leg only), taken as 3 % and at least 5 cm
        tol = 0.08 + max(0.05, 0.03 * float(walked[i] - walked[i0]))
        assert err_m < tol, f"step {st['step']}: ended {err_m:.3f} m from its waypoint (tolerance {tol:.3f} m)"


def test_watchdog_damps_when_lowstate_stops(tmp_path):
    bridge = Bridge(unique_domain(), *BRIDGE_ARGS, "--set", "bridge.stop_lowstate_after_s=6")
    try:
        rc, out, err = deploy(bridge.domain, tmp_path / "run", "--max-steps", "5")
    finally:
        summary = bridge.stop()
    assert rc == 1, err[-3000:]
    res = json.loads(out)
    assert res["safety_stop"] and "stale rt/lowstate" in res["exit_reason"] and "damping" in res["exit_reason"]
    assert "stale rt/lowstate" in err
    # damping reached the motors within 50 ms of the 50 ms deadline
    assert summary["damping_after_lowstate_stopped_ms"] is not None
    assert summary["damping_after_lowstate_stopped_ms"] < 50 + 50
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["safety_stop"] is True


def test_watchdog_damps_when_the_bridge_dies(tmp_path):
    bridge = Bridge(unique_domain(), *BRIDGE_ARGS)
    p = deploy(bridge.domain, tmp_path / "run", "--max-steps", "5", wait=False)
    t_end = time.monotonic() + 150
    seen = []
    while time.monotonic() < t_end:  # wait until the episode is under way
        line = p.stderr.readline()
        seen.append(line)
        if "step 1/" in line:
            break
    bridge.kill()
    out, err = p.communicate(timeout=60)
    err = "".join(seen) + err
    assert p.returncode == 1, err[-3000:]
    res = json.loads(out)
    assert res["safety_stop"] and "stale rt/lowstate" in res["exit_reason"]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    # the controller next to the motors judged the silence at its 50 ms limit
    assert metrics["controller"]["state_age_at_trip_ms"] < 50 + 20


@pytest.mark.parametrize("case", ["stale", "mllm"])
def test_preflight_refuses_before_any_motor_command(tmp_path, case):
    extra = ("--no-payload", "--set", "bridge.stop_lowstate_at_s=1.0") if case == "stale" else BRIDGE_ARGS
    bridge = Bridge(unique_domain(), *extra)
    try:
        args = () if case == "stale" else (
            "--mllm", "openai", "--set", "mllm.base_url=http://127.0.0.1:9/v1", "--set", 'mllm.api_key_env=""')
        rc, out, err = deploy(bridge.domain, tmp_path / "run", "--max-steps", "2", *args)
    finally:
        summary = bridge.stop()
    assert rc == 2, err[-3000:]
    assert "nothing moved" in err and "Traceback" not in err
    if case == "stale":
        assert "pre-flight: rt/lowstate" in err
    else:
        assert "pre-flight: mllm" in err and "127.0.0.1:9" in err
    assert summary, "the bridge printed no summary:\n" + "".join(bridge.stderr_lines[-20:])
    assert summary["lowcmd_received"] == 0  # no motor command from the deployment
    assert not {"StandDown", "ReleaseMode", "StandUp", "Move"} & set(summary["rpc_calls"])


def test_l2_b_on_the_wireless_controller_is_an_estop(tmp_path):
    bridge = Bridge(unique_domain(), *BRIDGE_ARGS)
    # enough steps that the press lands mid-episode even where starting the pressing process takes seconds
    p = deploy(bridge.domain, tmp_path / "run", "--max-steps", "60", wait=False)
    try:
        t_end = time.monotonic() + 150
        seen = []
        while time.monotonic() < t_end:  # the episode is under way
            line = p.stderr.readline()
            seen.append(line)
            if "step 1/" in line:
                break
        # press L2+B on the (simulated) wireless controller: LowState.wireless_remote carries it
        subprocess.run([PY, str(ROOT / "tests" / "dds" / "press_keys.py"), str(bridge.domain), "L2", "B"], env=env(),
                       cwd=ROOT, timeout=60, check=True)
        out, err = p.communicate(timeout=60)
    finally:
        summary = bridge.stop()
    assert p.returncode == 1, ("".join(seen) + err)[-3000:]
    res = json.loads(out)
    assert res["safety_stop"] and "e-stop: L2+B" in res["exit_reason"], {k: res.get(k) for k in (
        "safety_stop", "exit_reason", "steps", "outcome")}
    assert summary["lowcmd_applied"] > 0


@pytest.mark.parametrize("auto", [False, True], ids=["damps", "auto_recover"])
def test_a_fall_damps_or_with_auto_recover_the_robot_gets_up(tmp_path, auto):
    # the bridge knocks the robot over 2.5 s after our controller took the motors (a 400 N sideways push,
    # which throws it about 2 m): as it stands up or stands for the first capture, at its start pose, in
    # the open room (8 m x 8 m) where it lands clear of the walls. (Pushed later, in the small demo room,
    # a slow start once had it walking by then and threw it against a wall, where no recovery stand
    # rolls it over: it stayed propped at 35 deg.)
    bridge = Bridge(unique_domain(), *BRIDGE_ARGS, "--world", "open_room", "--set", "bridge.push_after_s=2.5",
                    "--set", "bridge.push_force_n=400")
    truth_file = tmp_path / "truth.jsonl"
    rec = start_truth(bridge.domain, truth_file, 50.0)
    try:
        rc, out, err = deploy(bridge.domain, tmp_path / "run", "--max-steps", "3", *(["--auto-recover"] if auto else []))
        time.sleep(2.0)  # the ground truth of a damped robot's fall: it goes on after the run has ended
    finally:
        rec.kill()
        rec.wait()
        bridge.stop()
    truth = read_truth(truth_file)
    down = [s for s in truth if max(abs(s["rpy"][0]), abs(s["rpy"][1])) > 1.0]
    assert down, "the push did not knock the robot over (ground truth)"
    res = json.loads(out)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["auto_recover"] is auto
    if not auto:  # the watchdogs damp as it falls (at the tilt limit, or a leg swinging past its speed limit)
        assert rc == 1, err[-3000:]
        assert res["safety_stop"] and "damping" in res["exit_reason"]
        assert metrics["recoveries"] == 0
    else:  # the recovery stand: back on its feet (ground truth), and the episode went on to its end
        assert rc == 0, err[-3000:]
        assert metrics["safety_stop"] is False and metrics["falls"] >= 1 and metrics["recoveries"] >= 1
        assert res["exit_reason"] in ("max_steps", "stop_called")
        t_down = down[0]["t"]
        up = [s for s in truth if s["t"] > t_down and s["pos"][2] > 0.25
              and max(abs(s["rpy"][0]), abs(s["rpy"][1])) < 0.2]
        assert up, "the robot never stood again (ground truth)"
        assert up[0]["t"] - t_down < 15.0


def test_the_console_estop_damps_through_the_watchdog_path(tmp_path):
    """`--human web`: the console page's E-STOP message trips the robot as the watchdog does (exit 1)."""
    import asyncio

    import websockets

    bridge = Bridge(unique_domain(), *BRIDGE_ARGS)
    p = deploy(bridge.domain, tmp_path / "run", "--max-steps", "5", "--trigger", "human", "--human", "web",
               "--console-port", "0", wait=False)
    try:
        t_end = time.monotonic() + 150
        seen, url = [], None
        while time.monotonic() < t_end:  # the episode is under way
            line = p.stderr.readline()
            seen.append(line)
            if line.startswith("console: http"):
                url = line.split()[1]
            if "step 1/" in line or (not line and p.poll() is not None):
                break

        async def press_estop():
            async with websockets.connect(url.replace("http", "ws") + "ws") as ws:
                assert json.loads(await ws.recv())["state"]["estop_available"] is True
                await ws.send(json.dumps({"type": "estop"}))
                while (reply := json.loads(await ws.recv()))["type"] != "ack":
                    pass
                return reply

        assert url is not None and "step 1/" in seen[-1], "".join(seen)[-3000:]
        assert asyncio.run(press_estop()) == {"type": "ack", "of": "estop"}
        out, err = p.communicate(timeout=60)
    finally:
        summary = bridge.stop()
    assert p.returncode == 1, ("".join(seen) + err)[-3000:]
    res = json.loads(out)
    assert res["safety_stop"] and "e-stop from the console" in res["exit_reason"]
    assert summary["lowcmd_applied"] > 0
