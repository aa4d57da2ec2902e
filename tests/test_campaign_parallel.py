"""Parallel campaigns: local workers and Ray give the serial result; killed campaigns resume exactly once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import find_episode, load_default_episodes
from talk2escape.campaign.evaluate import episode_seed, run_campaign

# tiny episodes: one reasoning step, a short walk, no kiss-icp (the scheduling is under test here)
TINY = {"navigation.max_steps": 1, "navigation.step_timeout_s": 2.0, "navigation.settle_s": 0.2,
        "navigation.depth_odometry": False}
VOLATILE = ("wall_time_s", "run_dir")  # wall clock and folder differ by construction


def _episodes(ids):
    pool = load_default_episodes()
    return [find_episode(pool, i) for i in ids]


def _metrics(out: Path) -> dict:
    rows = {}
    for f in sorted(out.glob("ep*/metrics.json")):
        m = json.loads(f.read_text())
        rows[f.parent.name] = {k: v for k, v in m.items() if k not in VOLATILE}
    return rows


def test_episode_seed_depends_on_campaign_seed_and_id_only():
    assert episode_seed(0, 3) == episode_seed(0, 3) != episode_seed(0, 4)
    assert episode_seed(1, 3) != episode_seed(0, 3)


def test_serial_and_two_workers_give_identical_metrics(tmp_path):
    cfg = RunConfig().with_overrides(TINY)
    eps = _episodes([1, 2, 3])
    serial = run_campaign(cfg, eps, tmp_path / "serial")
    parallel = run_campaign(cfg, eps, tmp_path / "parallel", workers=2)
    a, b = _metrics(tmp_path / "serial"), _metrics(tmp_path / "parallel")
    assert sorted(a) == ["ep1", "ep2", "ep3"] and a == b
    assert serial["mean"] == parallel["mean"] and not parallel["failed"]
    # each episode ran with its own seed, written into its folder
    assert RunConfig.load(tmp_path / "parallel" / "ep2").seed == episode_seed(0, 2)
    # each worker process recorded its peak memory; the summary reports max and mean per worker
    worker = json.loads((tmp_path / "parallel" / "ep2" / "worker.json").read_text())
    assert worker["backend"] == "local" and worker["pid"] != os.getpid() and worker["peak_rss_mb"] > 50
    mem = parallel["memory"]
    assert mem["workers"] == 3 and mem["peak_rss_mb_max"] >= mem["peak_rss_mb_mean"] > 50


def test_ray_backend_equals_serial(tmp_path):
    pytest.importorskip("ray")
    cfg = RunConfig().with_overrides(TINY)
    eps = _episodes([1, 2])
    run_campaign(cfg, eps, tmp_path / "serial")
    bad = eps[0].model_copy(update={"scene_id": "no/such_scene"})
    try:
        run_campaign(cfg, eps, tmp_path / "ray", workers=2, backend="ray")
        stamp = (tmp_path / "ray" / "ep1" / "metrics.json").stat().st_mtime_ns
        again = run_campaign(cfg, eps, tmp_path / "ray", workers=2, backend="ray")  # resumes: nothing to run
        failed = run_campaign(cfg, [bad], tmp_path / "ray_bad", workers=2, backend="ray")
    finally:
        import ray

        ray.shutdown()
    assert _metrics(tmp_path / "serial") == _metrics(tmp_path / "ray")
    assert (tmp_path / "ray" / "ep1" / "metrics.json").stat().st_mtime_ns == stamp and again["mean"]["episodes"] == 2
    # the folders came back from the tasks' temporary folders, naming their place in the campaign
    assert json.loads((tmp_path / "ray" / "ep1" / "metrics.json").read_text())["run_dir"] == str(tmp_path / "ray" / "ep1")
    assert json.loads((tmp_path / "ray" / "ep2" / "worker.json").read_text())["backend"] == "ray"
    # an episode that raises on Ray is retried once by the campaign, then recorded as failed with its error
    entry = failed["failed"][0]
    assert entry["attempts"] == 2 and len(entry["errors"]) == 2 and "no/such_scene" in entry["errors"][0]


def test_a_raising_worker_is_retried_once_then_recorded_as_failed(tmp_path):
    cfg = RunConfig().with_overrides(TINY)
    bad = _episodes([1])[0].model_copy(update={"scene_id": "no/such_scene"})
    summary = run_campaign(cfg, [bad], tmp_path / "c", workers=2)
    assert summary["mean"]["episodes"] == 0 and len(summary["failed"]) == 1
    failed = summary["failed"][0]
    assert failed["attempts"] == 2 and len(failed["errors"]) == 2 and "no/such_scene" in failed["errors"][0]


def test_killed_campaign_resumes_and_counts_every_episode_once(tmp_path):
    out = tmp_path / "c"
    sets = [f"--set={k}={v}" for k, v in TINY.items()]
    cmd = [sys.executable, "-m", "talk2escape.cli.main", "eval", "--out", str(out), "--episodes", "1,2,3",
           "--workers", "2", "--no-progress", *sets]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    parent = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # wait until a worker runs, then SIGKILL one worker and the parent
    deadline = time.time() + 120
    workers: list[int] = []
    while time.time() < deadline and not workers:
        time.sleep(0.5)
        out_ps = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(parent.pid)], capture_output=True,
                                text=True).stdout
        workers = [int(line.split()[0]) for line in out_ps.splitlines() if "spawn_main" in line]
    assert workers, "no worker started"
    time.sleep(1.0)
    try:
        os.kill(workers[0], signal.SIGKILL)
    except ProcessLookupError:  # that worker finished its episode first: killing the parent still cuts the campaign
        pass
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    time.sleep(2.0)  # orphaned workers notice their parent is gone and exit

    def alive(pid: int) -> bool:  # a zombie (reaped late by a container's init) is not running
        stat = subprocess.run(["ps", "-o", "stat=", "-p", str(pid)], capture_output=True, text=True).stdout.strip()
        return bool(stat) and not stat.startswith("Z")

    out_ps = subprocess.run(["ps", "-ww", "-eo", "pid=,args="], capture_output=True, text=True).stdout
    workers += [int(line.split()[0]) for line in out_ps.splitlines() if "spawn_main" in line and str(out) in line]
    assert not [pid for pid in workers if alive(pid)], "a worker outlived the campaign"
    done_before = sorted(p.parent.name for p in out.glob("ep*/metrics.json"))
    assert len(done_before) < 3
    again = subprocess.run(cmd + ["--json"], env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["episodes"]) == [1, 2, 3] and summary["mean"]["episodes"] == 3 and not summary["failed"]
    assert len(summary["per_episode"]) == 3


def test_grid_conditions_are_the_cross_product(tmp_path):
    from talk2escape.campaign.evaluate import CampaignError, grid_conditions, load_grid, parse_matrix

    axes = parse_matrix(["navigation.agent=navgpt,mapgpt", "dialogue.trigger=none,deviation"])
    conds = grid_conditions(axes)
    assert [name for name, _ in conds] == ["agent=navgpt__trigger=none", "agent=navgpt__trigger=deviation",
                                           "agent=mapgpt__trigger=none", "agent=mapgpt__trigger=deviation"]
    assert conds[1][1] == {"navigation.agent": "navgpt", "dialogue.trigger": "deviation"}
    grid = tmp_path / "g.yaml"
    grid.write_text("navigation.agent: [navgpt, mapgpt]\nfaults.preset: field\n")
    assert load_grid(grid) == {"navigation.agent": ["navgpt", "mapgpt"], "faults.preset": ["field"]}
    with pytest.raises(CampaignError, match="no such grid file"):
        load_grid(tmp_path / "missing.yaml")
    with pytest.raises(CampaignError, match="expected KEY=V1,V2"):
        parse_matrix(["dialogue.trigger"])


def test_a_grid_over_oracles_runs_the_no_dialogue_condition_once():
    """Without dialogue the oracle is never asked (and a run is deterministic): the paper grid's no-dialogue
    condition is one campaign per agent, not one per oracle; the report pairs it with every oracle."""
    from talk2escape.campaign.evaluate import grid_conditions, load_grid

    conds = dict(grid_conditions(load_grid(Path(__file__).parents[1] / "configs" / "paper_grid.yaml")))
    assert len(conds) == 3 * (1 + 2 * 4)
    assert conds["agent=mapgpt__trigger=none"] == {"navigation.agent": "mapgpt", "dialogue.trigger": "none"}
    assert conds["agent=mapgpt__oracle=geodesic__trigger=repeat"]["dialogue.oracle"] == "geodesic"
    assert not any("oracle" in name and name.endswith("trigger=none") for name in conds)
