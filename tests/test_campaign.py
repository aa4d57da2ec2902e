"""Campaigns resume: finished episodes are skipped, a half-written one runs again."""

from __future__ import annotations

import json

import pytest

from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import find_episode, load_default_episodes
from talk2escape.campaign.evaluate import run_campaign


def test_campaign_skips_done_and_reruns_a_dead_episode(tmp_path):
    eps = [find_episode(load_default_episodes(), 3)]
    cfg = RunConfig().with_overrides({"navigation.max_steps": 3, "navigation.depth_odometry": False})
    out = tmp_path / "campaign"
    first = run_campaign(cfg, eps, out)
    assert first["episodes"] == [3] and first["mean"]["episodes"] == 1
    metrics = (out / "ep3" / "metrics.json").read_text()

    log: list[str] = []
    again = run_campaign(cfg, eps, out, progress=log.append)
    assert any("skipped" in line for line in log)
    assert (out / "ep3" / "metrics.json").read_text() == metrics and again["mean"] == first["mean"]

    # a run that died half-way leaves a folder without metrics.json: it runs again, from scratch
    (out / "ep3" / "metrics.json").unlink()
    (out / "ep3" / "junk.txt").write_text("left by a crash")
    log.clear()
    run_campaign(cfg, eps, out, progress=log.append)
    assert any("running" in line for line in log) and not (out / "ep3" / "junk.txt").exists()
    assert json.loads((out / "ep3" / "metrics.json").read_text())["episode_id"] == 3

    with pytest.raises(ValueError, match="another configuration"):
        run_campaign(cfg.with_overrides({"seed": 7}), eps, out)
