"""Campaigns on a Ray cluster without a shared file system: episodes run in a temporary folder on their
node and their files come back to the driver; a node killed mid-campaign costs a re-run, never a count.
Also the queue's order (longest episode first) and the per-worker memory report."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import find_episode, load_default_episodes
from talk2escape.campaign.evaluate import (EpisodeTask, episode_seed, expected_cost, longest_first, memory_summary)
from talk2escape.campaign.worker import pack_run_folder, unpack_run_folder

TINY = {"navigation.max_steps": 1, "navigation.step_timeout_s": 2.0, "navigation.settle_s": 0.2,
        "navigation.depth_odometry": False}
REPO = Path(__file__).resolve().parents[1]


# ---- the queue's order ---------------------------------------------------------------------------
def _task(ep, label=""):
    return EpisodeTask(RunConfig(), ep, Path("/nonexistent") / f"ep{ep.episode_id}", label=label)


def test_the_queue_is_longest_first_and_keeps_a_grids_episodes_together():
    pool = load_default_episodes()
    eps = [find_episode(pool, i) for i in (3, 1, 9, 5)]  # geodesic 3.85, 13.05, 5.66, 8.48 m
    assert [round(expected_cost(e), 2) for e in eps] == [3.85, 13.05, 5.66, 8.48]
    order = [t.episode.episode_id for t in longest_first([_task(e) for e in eps])]
    assert order == [1, 5, 9, 3]
    # a grid: condition-major in, episode-major out, longest episode first, conditions in their order
    grid = [_task(e, c) for c in ("a", "b") for e in eps]
    assert [(t.episode.episode_id, t.label) for t in longest_first(grid)] == [
        (1, "a"), (1, "b"), (5, "a"), (5, "b"), (9, "a"), (9, "b"), (3, "a"), (3, "b")]
    # ties keep their order; without info the reference path's length counts, then the straight line
    same = [eps[0].model_copy(update={"episode_id": i, "info": {"geodesic_distance": 4.0}}) for i in (7, 2, 5)]
    assert [t.episode.episode_id for t in longest_first([_task(e) for e in same])] == [7, 2, 5]
    bare = eps[1].model_copy(update={"info": {}})
    ref = bare.reference_path
    assert expected_cost(bare) == pytest.approx(sum(
        sum((a - b) ** 2 for a, b in zip(p, q)) ** 0.5 for p, q in zip(ref, ref[1:])))
    straight = bare.model_copy(update={"reference_path": []})
    assert 0 < expected_cost(straight) < expected_cost(bare)


def test_a_returned_run_folder_lands_whole_and_names_its_new_place(tmp_path):
    node = tmp_path / "node" / "run"
    (node / "views").mkdir(parents=True)
    (node / "views" / "step_000_view_000.png").write_bytes(os.urandom(300_000))
    (node / "metrics.json").write_text(json.dumps({"episode_id": 4, "run_dir": str(node), "sr": 1.0}))
    blob = pack_run_folder(node)
    target = tmp_path / "campaign" / "ep4"
    target.mkdir(parents=True)
    (target / "stale.txt").write_text("from a killed run")
    unpack_run_folder(blob, target)
    assert sorted(p.relative_to(target).as_posix() for p in target.rglob("*") if p.is_file()) == [
        "metrics.json", "views/step_000_view_000.png"]
    assert (target / "views" / "step_000_view_000.png").read_bytes() == \
        (node / "views" / "step_000_view_000.png").read_bytes()
    assert json.loads((target / "metrics.json").read_text())["run_dir"] == str(target)
    assert not list(target.parent.glob(".incoming-*"))


def test_memory_summary_reports_max_and_mean_peak_rss_per_worker():
    mem = memory_summary({"1": {"peak_rss_mb": 400.0, "host": "a"}, "2": {"peak_rss_mb": 600.0, "host": "b"},
                          "3": {"host": "a"}})
    assert mem["workers"] == 2 and mem["peak_rss_mb_max"] == 600.0 and mem["peak_rss_mb_mean"] == 500.0
    assert mem["hosts"] == ["a", "b"] and mem["peak_rss_mb"] == {"1": 400.0, "2": 600.0}
    assert memory_summary({}) == {"workers": 0}


# ---- a real two-node cluster ---------------------------------------------------------------------
@dataclass
class Cluster:
    address: str
    env: dict
    root: Path
    head: subprocess.Popen
    node: subprocess.Popen

    def tmpdir(self, name: str) -> Path:  # TMPDIR of the node's Ray workers: where its episodes run
        return self.root / f"{name}-tmp"


def _free_port() -> int:
    # an ephemeral port: outside the range Ray gives its workers (10002-19999)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_line(log: Path, text: str, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if log.exists() and text in log.read_text(errors="replace"):
            return
        if proc.poll() is not None:
            break
        time.sleep(0.5)
    raise AssertionError(f"ray start did not say {text!r}:\n{log.read_text(errors='replace')[-3000:]}")


def _stop(proc: subprocess.Popen) -> None:
    """Stop one `ray start --block` and everything it started (its own process group)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=5)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    try:  # the raylet, the GCS and the workers it left, if any
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pass


@pytest.fixture
def ray_cluster():
    """Head and one worker node, one CPU each, as separate `ray start` process groups on this machine,
    each with its own --temp-dir and TMPDIR; torn down whatever the test does."""
    pytest.importorskip("ray")
    ray_bin = Path(sys.executable).with_name("ray")
    root = Path(tempfile.mkdtemp(prefix="t2e-ray-", dir="/tmp"))  # short: Ray's sockets live under --temp-dir
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32),  # token authentication, as on a real cluster
           "RAY_USAGE_STATS_ENABLED": "0", "PYTHONPATH": str(REPO)}
    env.pop("RAY_ADDRESS", None)
    port = _free_port()
    procs: list[subprocess.Popen] = []

    def start(name: str, temp_dir: Path, *args: str) -> subprocess.Popen:
        (root / f"{name}-tmp").mkdir()
        log = root / f"{name}.log"
        with open(log, "w") as f:
            proc = subprocess.Popen([str(ray_bin), "start", "--block", "--num-cpus=1", "--node-ip-address=127.0.0.1",
                                     f"--temp-dir={temp_dir}", "--disable-usage-stats", *args],
                                    env={**env, "TMPDIR": str(root / f"{name}-tmp")}, stdout=f,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(proc)
        _wait_for_line(log, "Ray runtime started", proc, timeout=120)
        return proc

    try:
        # the head's --temp-dir is ROOT/ray, where a driver with RAY_TMPDIR=ROOT finds it for --ray-address auto
        # (as one on a node finds /tmp/ray/ray_current_cluster)
        head = start("head", root / "ray", "--head", f"--port={port}", "--include-dashboard=false")
        node = start("node", root / "node", f"--address=127.0.0.1:{port}")
        yield Cluster(f"127.0.0.1:{port}", {**env, "RAY_TMPDIR": str(root)}, root, head, node)
    finally:
        for proc in reversed(procs):
            _stop(proc)
        shutil.rmtree(root, ignore_errors=True)


def _running_on(tmp: Path, seeds: dict[int, int]) -> int | None:
    """The episode a node runs now: a temporary run folder of ours there, its id read from its config."""
    for work in tmp.glob("t2e-ep-*"):
        try:
            return seeds.get(RunConfig.load(work / "run").seed)
        except Exception:  # noqa: BLE001 - not written yet, or being removed
            continue
    return None


@pytest.mark.timeout(600)
def test_a_campaign_on_two_nodes_survives_a_node_killed_mid_campaign(ray_cluster, tmp_path):
    out = tmp_path / "campaign"  # the driver's folder; the Ray workers run their episodes under their TMPDIR
    ids = [1, 5, 9, 3, 7, 11]  # enough that the node runs a second one even when it starts late on a loaded machine
    seeds = {episode_seed(0, i): i for i in ids}
    cmd = [sys.executable, "-m", "talk2escape.cli.main", "eval", "--out", str(out),
           "--episodes", ",".join(map(str, ids)), "--backend", "ray", "--ray-address", "auto",
           "--workers", "2", "--no-progress", *[f"--set={k}={v}" for k, v in TINY.items()]]
    node_tmp, head_tmp = ray_cluster.tmpdir("node"), ray_cluster.tmpdir("head")
    t0 = time.time()
    with open(tmp_path / "driver.out", "w") as stdout, open(tmp_path / "driver.err", "w") as stderr:
        driver = subprocess.Popen(cmd, env=ray_cluster.env, stdout=stdout, stderr=stderr)
    killed = None
    try:
        # wait until one episode of the worker node has reached the driver and the node runs another: kill it
        deadline = time.time() + 400
        while time.time() < deadline and driver.poll() is None and killed is None:
            landed = [json.loads(p.read_text()) for p in out.glob("ep*/worker.json")]
            if any(w["workdir"].startswith(str(node_tmp)) for w in landed):
                killed = _running_on(node_tmp, seeds)
                if killed is not None:
                    os.killpg(ray_cluster.node.pid, signal.SIGKILL)
                    ray_cluster.node.wait(timeout=30)
            time.sleep(0.2)
        assert killed is not None, "the worker node never ran a second episode before the campaign ended"
        driver.wait(timeout=max(30.0, deadline - time.time()))
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
    elapsed = time.time() - t0
    stdout_text = (tmp_path / "driver.out").read_text()
    assert driver.returncode == 0, (tmp_path / "driver.err").read_text()[-4000:]

    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["episodes"]) == sorted(ids) and summary["mean"]["episodes"] == len(ids)
    assert not summary["failed"] and len(summary["per_episode"]) == len(ids)
    assert sorted(r["episode_id"] for r in summary["per_episode"]) == sorted(ids)  # each exactly once

    # every run folder is on the driver, whole, naming its place there
    workers = {}
    for i in ids:
        ep = out / f"ep{i}"
        files = {p.relative_to(ep).as_posix() for p in ep.rglob("*") if p.is_file()}
        assert {"metrics.json", "worker.json", "config.yaml", "log.mcap", "transcript.jsonl"} <= files, files
        assert any(f.startswith("views/") and f.endswith(".png") for f in files)
        assert json.loads((ep / "metrics.json").read_text())["run_dir"] == str(ep)
        assert RunConfig.load(ep).seed == episode_seed(0, i)
        workers[i] = w = json.loads((ep / "worker.json").read_text())
        assert w["backend"] == "ray" and w["peak_rss_mb"] > 50
        assert not w["workdir"].startswith(str(out)) and not Path(w["workdir"]).exists()  # removed on the node
    from_node = [i for i, w in workers.items() if w["workdir"].startswith(str(node_tmp))]
    assert from_node and killed not in from_node
    # the killed episode (read off its run folder on the node when the node was killed) ran again on the head, and
    # only that run counts (whether the node's attempt still has its folder depends on how fast its worker died)
    assert workers[killed]["workdir"].startswith(str(head_tmp))
    assert ray_cluster.node.poll() is not None and ray_cluster.head.poll() is None

    mem = summary["memory"]
    assert mem["workers"] == len(ids) and mem["peak_rss_mb_max"] >= mem["peak_rss_mb_mean"] > 50
    assert "peak RSS/worker max=" in stdout_text
    print(f"\ncampaign of {len(ids)} episodes on 2 nodes, node killed during ep{killed}: {elapsed:.0f} s; "
          f"{stdout_text.strip()}\nmemory: {json.dumps(mem)}")
