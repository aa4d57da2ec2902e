"""`t2e sysid collect` against `t2e sim serve --reality`: Unitree's SDK over CycloneDDS on loopback."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml

from dds_peers import PY, ROOT, Bridge, env, unique_domain

pytest.importorskip("unitree_sdk2py")


def collect(domain, out, *args, timeout=300):
    return subprocess.run([PY, "-m", "talk2escape.cli.main", "sysid", "collect", "--network", "lo", "--domain-id",
                           str(domain), "--out", str(out), *args], capture_output=True, text=True, timeout=timeout,
                          env=env(), cwd=ROOT)


def test_collect_logs_the_plan_and_never_sees_the_reality(tmp_path):
    reality = tmp_path / "reality.yaml"
    reality.write_text("motor_strength: 0.9\npayload_mass_kg: 1.0\ncommand_latency_s: 0.004\n")
    bridge = Bridge(unique_domain(), "--world", "empty", "--reality", str(reality),
                    "--set", "bridge.lockstep_wait_s=0.02", "--set", "bridge.frame_rate_hz=1")
    try:
        out = collect(bridge.domain, tmp_path / "log", "--seconds", "30")
    finally:
        bridge.stop()
    assert out.returncode == 0, out.stderr[-3000:]
    assert "plan floor, 30.0 of 30.0 s" in out.stdout
    from talk2escape.validation.log import read_robot_log

    log = read_robot_log(tmp_path / "log")
    assert len(log.t) >= 15000 and len(log.cmd_t) == 15000
    assert np.all(np.diff(log.t) > 0) and log.meta["plan"] == "floor"
    # the sway swept the payload's servo over its own link, and its measured angle came back on the robot's clock
    assert log.meta["servo_sweeps"] == ["sway"] and len(log.servo_t) > 2000 and np.ptp(log.servo_angle) > 1.5
    assert log.t[0] - 0.1 < log.servo_t[0] and log.servo_t[-1] < log.t[-1] + 0.1
    # the deploy side's configuration is the nominal robot: the reality stayed in the bridge process
    robot = yaml.safe_load((tmp_path / "log" / "config.yaml").read_text())["robot"]
    assert robot["motor_strength"] == 1.0 and robot["payload_mass_kg"] == 0.0
    assert json.loads((tmp_path / "log" / "collect.json").read_text())["stopped"] is None


def test_collect_refuses_a_robot_that_fails_preflight(tmp_path):
    bridge = Bridge(unique_domain(), "--world", "empty", "--no-payload", "--set", "bridge.battery_soc=5")
    try:
        out = collect(bridge.domain, tmp_path / "log", "--seconds", "30", "--no-servo", timeout=120)
    finally:
        bridge.stop()
    assert out.returncode == 2
    assert "battery" in out.stderr and "nothing moved" in out.stderr and "Traceback" not in out.stderr
