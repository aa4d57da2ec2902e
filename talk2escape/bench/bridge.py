"""``t2e bench bridge``: the simulator as a DDS robot, measured from a client on loopback.

It starts ``t2e sim serve`` in a subprocess and, from this process (a client, as a user's program is):

1. counts ``rt/lowstate`` for a few seconds: rate, tick steps, CRC;
2. walks the robot through the sport API (StandUp, BalanceStand, ``Move``) and compares the bridge's
   sim-only ground-truth velocity with the commands (the sport service is the project's MPC);
3. releases the sport service (motion_switcher) and measures the LowCmd -> LowState round trip: each
   command carries a unique feed-forward torque on one motor (kp = kd = 0 on a lying robot), and the
   round trip ends when a LowState reports that torque as the motor's estimated torque;
4. stops the bridge and reads its own counters: real-time factor while serving, overruns, the longest
   gap between two rt/lowstate writes, CRC drops.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from talk2escape.sim.bridge_process import BridgeProcess

from talk2escape.tuning.testbed import FALL_ANGLE

ROOT = Path(__file__).resolve().parents[2]


def _start_bridge(domain: int, extra: list[str]) -> BridgeProcess:
    return BridgeProcess(domain, ["--no-payload", *extra])


def _stop_bridge(p: BridgeProcess) -> dict:
    return p.stop()


def _pct(values, q) -> float | None:
    return round(float(np.percentile(values, q)), 3) if len(values) else None


def run_bridge_bench(domain: int = 201, rate_window_s: float = 3.0, roundtrips: int = 2000,
                     move_s: float = 4.0, bridge_args: list[str] | None = None, poll_s: float = 0.0001) -> dict:
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowCmd_, LowState_

    from talk2escape.robot.sport_rpc import sport_client
    from talk2escape.robot.unitree_dds import (TOPIC_LOWCMD, TOPIC_LOWSTATE, LatestSample, RawWriter, init_dds,
                                               make_realtime, participant, quiet_gc, raise_priority)
    from talk2escape.robot.unitree_wire import LOW_STATE_WIRE, LowCmdEncoder, decode_lowstate
    from talk2escape.sim.bridge_msgs import TOPIC_SIM_TRUTH, SimTruth_

    bridge = _start_bridge(domain, bridge_args or [])
    result: dict = {"device": "this machine (loopback)", "domain_id": domain, "client_poll_s": round(poll_s, 7)}
    try:
        raise_priority(-10)
        init_dds(domain, "lo")
        state = LatestSample(TOPIC_LOWSTATE, LowState_, lambda b: decode_lowstate(LOW_STATE_WIRE.from_bytes(b)),
                             poll_s=poll_s)
        truth = DataReader(participant(), Topic(participant(), TOPIC_SIM_TRUTH, SimTruth_))
        quiet_gc()
        make_realtime(20)  # the client is a control loop too (a user's runs at real-time priority)
        # 1. rt/lowstate as a client sees it
        ticks, crc_ok = [], True
        t0 = time.monotonic()
        n_seen = 0
        while time.monotonic() - t0 < rate_window_s:
            for data in state.reader.take():
                d = decode_lowstate(LOW_STATE_WIRE.from_bytes(data))
                ticks.append(d.tick)
                crc_ok &= d.crc_ok
                n_seen += 1
            time.sleep(0.0005)
        wall = time.monotonic() - t0
        steps = np.diff(ticks) if len(ticks) > 1 else np.zeros(0)
        result["lowstate_rate_hz"] = round(n_seen / wall, 1)
        result["lowstate_tick_step_ms_median"] = float(np.median(steps)) if len(steps) else None
        result["lowstate_ticks_missed"] = int(np.sum(np.maximum(steps - 2, 0)) // 2) if len(steps) else None
        result["lowstate_crc_ok"] = bool(crc_ok)

        # 2. sport Move tracking, judged by the bridge's ground truth
        sc = sport_client("sport")
        sc.StandUp()
        time.sleep(2.0)
        sc.BalanceStand()
        time.sleep(1.0)
        move = {}
        for name, cmd in (("forward", (0.4, 0.0, 0.0)), ("turn", (0.0, 0.0, 0.6)), ("side", (0.0, 0.2, 0.0))):
            samples = []
            t0 = time.monotonic()
            while time.monotonic() - t0 < move_s:
                sc.Move(*cmd)
                if time.monotonic() - t0 > move_s / 2:  # the second half: past the command ramp
                    samples += [s for s in truth.take(32) if isinstance(s, SimTruth_)]
                else:
                    truth.take(32)
                time.sleep(0.05)
            v = np.array([s.lin_vel_world for s in samples])
            yaw = np.array([s.rpy[2] for s in samples])
            t = np.array([s.sim_time for s in samples])
            if len(samples) > 3:
                vb = np.stack([np.cos(yaw) * v[:, 0] + np.sin(yaw) * v[:, 1],
                               -np.sin(yaw) * v[:, 0] + np.cos(yaw) * v[:, 1]], 1)
                wz = np.diff(np.unwrap(yaw)) / np.maximum(np.diff(t), 1e-6)
                move[name] = {"command": list(cmd), "vx_mean": round(float(vb[:, 0].mean()), 3),
                              "vy_mean": round(float(vb[:, 1].mean()), 3), "wz_mean": round(float(wz.mean()), 3),
                              "vx_rmse": round(float(np.sqrt(np.mean((vb[:, 0] - cmd[0]) ** 2))), 3),
                              "vy_rmse": round(float(np.sqrt(np.mean((vb[:, 1] - cmd[1]) ** 2))), 3),
                              "wz_rmse": round(float(np.sqrt(np.mean((wz - cmd[2]) ** 2))), 3),
                              "min_height_m": round(float(min(s.position[2] for s in samples)), 3)}
            sc.Move(0.0, 0.0, 0.0)
            time.sleep(1.0)
        result["sport_move"] = move

        # 3. LowCmd -> LowState round trip on a lying, released robot
        from unitree_sdk2py.comm.motion_switcher.motion_switcher_client import MotionSwitcherClient

        msc = MotionSwitcherClient()
        msc.SetTimeout(3.0)
        msc.Init()
        sc.StandDown()
        time.sleep(2.0)
        msc.ReleaseMode()
        time.sleep(0.5)
        writer = RawWriter(TOPIC_LOWCMD, LowCmd_)
        enc = LowCmdEncoder()
        zeros = np.zeros(12)
        pending: dict[int, float] = {}
        rtts: list[float] = []
        k = 0
        count = state.count
        t_end = time.monotonic() + 60
        while len(rtts) < roundtrips and time.monotonic() < t_end:
            if not state.wait_newer(count, 0.05):
                continue
            count = state.count
            d = state.value
            code = int(round((float(d.tau_est[0]) - 0.5) / 0.001))  # the torque this state reports
            if code in pending:
                rtts.append((state.t_arrival - pending.pop(code)) * 1e3)
            # answer this state at once, as a control loop does, with a torque no earlier command had
            k = (k + 1) % 1000
            tau = zeros.copy()
            tau[0] = 0.5 + 0.001 * k
            pending[k] = time.monotonic()
            writer.write(enc.encode(zeros, zeros, zeros, zeros, tau))
            for old in [c for c, t in pending.items() if time.monotonic() - t > 0.5]:
                pending.pop(old)
        result["lowcmd_roundtrip_ms_p50"] = _pct(rtts, 50)
        result["lowcmd_roundtrip_ms_p90"] = _pct(rtts, 90)
        result["lowcmd_roundtrip_ms_p95"] = _pct(rtts, 95)
        result["lowcmd_roundtrip_ms_p99"] = _pct(rtts, 99)
        result["lowcmd_roundtrip_ms_max"] = _pct(rtts, 100)
        result["roundtrips"] = len(rtts)
    finally:
        summary = _stop_bridge(bridge)
    result["real_time_factor"] = summary.get("real_time_factor")
    result["bridge"] = {k: summary.get(k) for k in ("sim_time_s", "ticks", "overruns", "max_lowstate_gap_ms",
                                                    "lowstate_gaps_over_10ms", "lowcmd_applied", "lowcmd_late_steps",
                                                    "crc_dropped", "lowstate_interval_ms_p1",
                                                    "lowstate_interval_ms_p50", "lowstate_interval_ms_p99")}
    return result


def waypoint_errors(run_dir: Path, truth: list[dict]) -> list[dict]:
    """Where the bridge's ground truth put the robot at the end of each step, against the waypoint the
    step chose (both in the deployment's map frame: the pose at the loop's start)."""
    est = np.load(Path(run_dir) / "trajectory.npz")["estimate"]
    T = np.array([[s["t"], s["pos"][0], s["pos"][1], s["rpy"][2]] for s in truth])
    i0 = int(np.argmin(abs(T[:, 0] - est[0, 0])))
    x0, y0, th0 = T[i0, 1:4]
    c, s = math.cos(-th0), math.sin(-th0)
    out = []
    for line in (Path(run_dir) / "transcript.jsonl").read_text().splitlines():
        st = json.loads(line)
        wp = st.get("waypoint")
        if not wp:
            continue
        i = int(np.argmin(abs(T[:, 0] - st["time"])))
        d = T[i, 1:3] - (x0, y0)
        at = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        out.append({"step": st["step"], "status": wp["status"], "waypoint": np.round(wp["world_xy"], 3).tolist(),
                    "true_end": np.round(at, 3).tolist(),
                    "error_m": round(float(np.linalg.norm(at - np.asarray(wp["world_xy"]))), 3),
                    "travelled_m": round(float(wp["travelled_m"]), 3)})
    return out


def run_deploy_bench(domain: int = 202, out_dir: Path | None = None, deploy_args: list[str] | None = None,
                     bridge_args: list[str] | None = None, timeout_s: float = 400.0) -> dict:
    """`t2e deploy` against `t2e sim serve`, judged by the bridge's ground truth."""
    import tempfile

    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from talk2escape.robot.unitree_dds import init_dds, participant
    from talk2escape.sim.bridge_msgs import TOPIC_SIM_TRUTH, SimTruth_

    out_dir = Path(out_dir or tempfile.mkdtemp(prefix="t2e_bench_deploy_"))
    p = BridgeProcess(domain, list(bridge_args or []))
    init_dds(domain, "lo")
    reader = DataReader(participant(), Topic(participant(), TOPIC_SIM_TRUTH, SimTruth_))
    truth: list[dict] = []
    cmd = [sys.executable, "-m", "talk2escape.cli.main", "deploy", "--network", "lo", "--domain-id", str(domain),
           "--out", str(out_dir / "run"), "--json", *(deploy_args or [])]
    d = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    t0 = time.monotonic()
    while d.poll() is None and time.monotonic() - t0 < timeout_s:
        for s in reader.take(64):
            if isinstance(s, SimTruth_):
                truth.append({"t": s.sim_time, "pos": list(s.position), "rpy": list(s.rpy)})
        time.sleep(0.02)
    if d.poll() is None:
        d.kill()
    out, err = d.communicate()
    summary = _stop_bridge(p)
    result = {"returncode": d.returncode, "deploy": json.loads(out) if out.strip().startswith("{") else None,
              "stderr_tail": err.strip().splitlines()[-3:]}
    run = out_dir / "run"
    if (run / "trajectory.npz").exists() and truth:
        result["waypoints"] = waypoint_errors(run, truth)
        # a fall tips the trunk; lying down on purpose (StandDown before our controller takes over, the
        # sit-down at the end) keeps it level, so the trunk's height alone cannot tell them apart
        tilt = max(max(abs(s["rpy"][0]), abs(s["rpy"][1])) for s in truth)
        result["max_tilt_rad_in_truth"] = round(float(tilt), 3)
        result["fell_in_truth"] = bool(tilt > FALL_ANGLE)
    result["bridge"] = {k: summary.get(k) for k in ("real_time_factor", "lowcmd_applied", "lowcmd_late_steps",
                                                    "crc_dropped", "rpc_calls", "damping_after_lowstate_stopped_ms")}
    return result
