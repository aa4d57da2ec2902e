"""`t2e sim serve` against clients that use only Unitree SDK2, and the UnitreeGo2 driver: real CycloneDDS on
loopback, a unique domain per bridge, ground truth from the bridge's sim-only topic."""
from __future__ import annotations

import math

import numpy as np
import pytest

from dds_peers import Bridge, last_json, read_truth, run_py, start_truth, unique_domain

pytest.importorskip("unitree_sdk2py")


@pytest.fixture(scope="module")
def bridge():
    b = Bridge(unique_domain(), "--no-payload", "--world", "empty")  # room to walk twice
    yield b
    b.stop()


def _window(truth, t0, t1):
    return [s for s in truth if t0 <= s["wall"] <= t1]


def test_sdk_client_sport_api_walks_the_robot(bridge, tmp_path):
    truth_file = tmp_path / "truth.jsonl"
    rec = start_truth(bridge.domain, truth_file, 25.0)
    r = run_py("sdk_client.py", bridge.domain, "sport", timeout=90)
    rec.kill()
    rec.wait()
    assert r.returncode == 0, r.stderr[-2000:]
    out = last_json(r.stdout)
    # rt/lowstate: ticks in ms of robot time, 2 ms apart, every packet's CRC valid
    assert out["ticks_increasing"] and out["crc_ok"]
    assert out["tick_step_ms_median"] == 2
    assert out["lowstate_rate_hz"] > 250  # what a pure-Python SDK subscriber receives; the bench measures the rate
    assert out["StandUp"] == 0 and out["BalanceStand"] == 0 and out["StopMove"] == 0
    truth = read_truth(truth_file)
    before = _window(truth, out["t_move_start"] - 0.3, out["t_move_start"])
    after = _window(truth, out["t_move_end"], out["t_move_end"] + 0.3)
    assert before and after
    dx = after[-1]["pos"][0] - before[-1]["pos"][0]
    dy = after[-1]["pos"][1] - before[-1]["pos"][1]
    assert dx > 0.6, f"Move(0.4, 0, 0) for 3 s walked only {dx:.2f} m forward"
    assert abs(dy) < 0.3
    walking = _window(truth, out["t_move_start"], out["t_move_end"])
    assert min(s["pos"][2] for s in walking) > 0.2  # walked on its legs, never fell
    assert max(max(abs(s["rpy"][0]), abs(s["rpy"][1])) for s in walking) < 0.3
    stopped = _window(truth, out["t_stopped"], out["t_stopped_end"])
    assert stopped and max(math.hypot(*s["vel"][:2]) for s in stopped) < 0.12  # StopMove stops it


def test_sdk_client_lowlevel_after_release_and_bad_crc_ignored(bridge, tmp_path):
    truth_file = tmp_path / "truth.jsonl"
    rec = start_truth(bridge.domain, truth_file, 30.0)
    r = run_py("sdk_client.py", bridge.domain, "lowlevel", timeout=90)
    rec.kill()
    rec.wait()
    assert r.returncode == 0, r.stderr[-2000:]
    out = last_json(r.stdout)
    assert out["mode_before"]["name"] == "normal"
    assert out["mode_after"]["name"] == ""  # released: rt/lowcmd drives the motors
    truth = read_truth(truth_file)
    lying = _window(truth, out["t_stand_start"] - 0.3, out["t_stand_start"])
    assert lying and lying[-1]["pos"][2] < 0.15 and not lying[-1]["sport_active"]
    hold = _window(truth, out["t_hold"] - 0.5, out["t_hold"])
    assert hold and min(s["pos"][2] for s in hold) > 0.22, "the LowCmd stand hold did not keep it standing"
    bad = _window(truth, out["t_hold"], out["t_bad_end"])
    assert bad[-1]["crc_dropped"] - bad[0]["crc_dropped"] >= 0.8 * out["bad_crc_sent"] - 50
    # the crouch asked for by the bad packets never happened
    assert min(s["pos"][2] for s in bad) > 0.22


@pytest.mark.slow  # ~55 s; in the default run test_deploy's lowlevel episode walks our MPC over rt/lowcmd end to end
def test_unitree_go2_trots_over_dds(tmp_path):
    # lockstep (at most 0.1 s a step): a shared CI machine misses 500 Hz deadlines by tens of ms now and
    # then, and a trot whose commands arrive that late falls; here the physics waits for them instead
    bridge = Bridge(unique_domain(), "--no-payload", "--world", "empty", "--set", "bridge.lockstep_wait_s=0.1")
    truth_file = tmp_path / "truth.jsonl"
    rec = start_truth(bridge.domain, truth_file, 40.0)
    try:
        r = run_py("go2_trot.py", bridge.domain, timeout=120)
    finally:
        rec.kill()
        rec.wait()
        summary = bridge.stop()
    assert r.returncode == 0, r.stdout[-1000:] + r.stderr[-2000:]
    out = last_json(r.stdout)
    assert out["state_rate_hz"] > 400
    truth = read_truth(truth_file)
    walk = _window(truth, out["t_walk_start"], out["t_walk_end"])
    assert walk
    d = math.hypot(walk[-1]["pos"][0] - walk[0]["pos"][0], walk[-1]["pos"][1] - walk[0]["pos"][1])
    assert d > 0.4, f"trot at 0.3 m/s for 3 s moved {d:.2f} m"
    assert min(s["pos"][2] for s in walk) > 0.2
    assert out["controller_mode"] == "balance" and not out["tripped"]
    assert summary["lowcmd_applied"] > 1000 and summary["crc_dropped"] == 0


def test_the_first_read_starts_at_the_newest_state(bridge):
    """A controller that starts seconds after connecting (the sport service's release takes that long) must not
    take the queued states of a robot that has moved since for its first one (it lay down meanwhile)."""
    r = run_py("first_read.py", bridge.domain, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    out = last_json(r.stdout)
    assert len(out["first_ticks"]) == 1
    assert out["first_ticks"][0] - out["queued_tick"] > 1500  # ms: not the state of 2 s ago
    assert out["newest_tick"] - out["first_ticks"][0] < 50
