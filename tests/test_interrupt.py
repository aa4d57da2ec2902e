"""A run stopped by SIGINT or SIGTERM keeps what it did: a closed MCAP and its metrics as far as it got."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_closes_its_log_and_writes_metrics(tmp_path, sig):
    from mcap.reader import SeekingReader

    out = tmp_path / "run"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    p = subprocess.Popen([sys.executable, "-m", "talk2escape.cli.main", "run", "--episode", "1", "--out", str(out),
                          "--set", "navigation.max_steps=30"], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True, env=env)
    deadline = time.monotonic() + 300
    for line in p.stderr:
        if "step 2/" in line or time.monotonic() > deadline:  # step 1 is done
            break
    p.send_signal(sig)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 130, err[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and "interrupted" in metrics["exit_reason"]
    assert metrics["steps"] >= 1
    with open(out / "log.mcap", "rb") as f:
        reader = SeekingReader(f)
        topics = {ch.topic for ch in reader.get_summary().channels.values()}
    assert "/pose/estimate" in topics
