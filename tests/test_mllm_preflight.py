"""An unreachable MLLM stops a run before the robot moves; one that dies mid-run aborts the episode."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from talk2escape.cli.main import app
from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import find_episode, load_default_episodes
from talk2escape.navigation.mllm.health import MllmUnreachableError, check_mllm
from talk2escape.campaign.evaluate import run_campaign

DEAD_URL = "http://127.0.0.1:9/v1"  # the discard port: nothing listens, connections are refused


def test_check_names_the_server_when_unreachable():
    cfg = RunConfig().with_overrides({"mllm.backend": "openai", "mllm.base_url": DEAD_URL, "mllm.api_key_env": ""})
    with pytest.raises(MllmUnreachableError, match=r"127\.0\.0\.1:9/v1.*mllm\.base_url"):
        check_mllm(cfg.mllm, timeout_s=2.0)


def test_check_names_the_missing_key_variable(monkeypatch):
    monkeypatch.delenv("T2E_TEST_KEY", raising=False)
    cfg = RunConfig().with_overrides({"mllm.backend": "openai", "mllm.base_url": "https://api.example.com/v1",
                                      "mllm.api_key_env": "T2E_TEST_KEY"})
    with pytest.raises(MllmUnreachableError, match="T2E_TEST_KEY is not set"):
        check_mllm(cfg.mllm)


def test_offline_needs_no_check():
    assert check_mllm(RunConfig().mllm) is None


def test_run_stops_before_the_robot_moves(tmp_path):
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "--mllm", "openai", "--set", f"mllm.base_url={DEAD_URL}",
                                      "--set", "mllm.api_key_env=", "--out", str(out)])
    assert result.exit_code == 3
    assert "127.0.0.1:9/v1" in result.output and "mllm.base_url" in result.output
    assert not out.exists()  # no run folder: no robot was built, nothing moved


def test_consecutive_failures_abort_the_episode_and_the_campaign_marks_it_failed(tmp_path):
    cfg = RunConfig().with_overrides({"mllm.backend": "openai", "mllm.base_url": DEAD_URL, "mllm.api_key_env": "",
                                      "mllm.max_consecutive_failures": 3, "mllm.max_reasks": 2,
                                      "navigation.max_steps": 5, "navigation.settle_s": 0.2,
                                      "navigation.depth_odometry": False})
    eps = [find_episode(load_default_episodes(), 1)]
    summary = run_campaign(cfg, eps, tmp_path / "c")
    assert summary["mean"]["episodes"] == 0
    assert [f["episode_id"] for f in summary["failed"]] == [1]
    assert "aborted_mllm" in summary["failed"][0]["errors"][0]
    import json

    m = json.loads((tmp_path / "c" / "ep1" / "metrics.json").read_text())
    assert m["status"] == "aborted_mllm" and m["steps"] == 1 and m["fallbacks"] == 0
