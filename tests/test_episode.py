"""Whole episodes: the Go2 walks under MPC in a house, the agent answers through real clients.

Each episode here is the easy kind (the goal landmark is visible from the start) so it takes
seconds of simulated time; the long dialogue campaigns are in test_dialogue_episode.py (slow).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from openai_server import Reply, ScriptedServer
from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import find_episode, load_default_episodes
from talk2escape.mission.episode import EpisodeRunner

EASY_EPISODE = 3  # house 0: "Walk straight toward the gray wardrobe ..." (goal visible from the start)


@pytest.fixture(scope="module")
def easy_episode():
    return find_episode(load_default_episodes(), EASY_EPISODE)


@pytest.fixture(scope="module")
def offline_run(easy_episode, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("offline")
    cfg = RunConfig().with_overrides({"navigation.max_steps": 6})
    return EpisodeRunner(cfg, easy_episode, run_dir).run()


def test_offline_agent_reaches_the_goal_of_an_easy_episode(offline_run, easy_episode):
    m = offline_run.metrics
    assert m["sr"] == 1.0 and m["stop_called"] and not m["fell"]
    # ground truth: the final position is within the success radius of the goal
    gt = np.load(Path(m["run_dir"]) / "trajectory.npz")["ground_truth"]
    final = gt[-1, 1:3]
    assert np.linalg.norm(final - easy_episode.goal_ours[:2]) < 3.0
    # it walked there: the base moved more than a metre and the time advanced by its own legs
    assert np.linalg.norm(final - gt[0, 1:3]) > 1.0 and m["sim_time_s"] > 3.0
    assert m["mllm"] == "offline" and m["fallbacks"] == 0


def test_run_folder_has_everything(offline_run):
    d = Path(offline_run.metrics["run_dir"])
    for name in ["config.yaml", "metrics.json", "transcript.jsonl", "map.png", "trajectory.npz", "log.mcap",
                 "mllm_cache.sqlite"]:
        assert (d / name).exists(), name
    assert list((d / "sheets").glob("step_*.png")) and list((d / "views").glob("step_000_view_*.png"))
    records = [json.loads(line) for line in (d / "transcript.jsonl").read_text().splitlines()]
    assert len(records) == offline_run.metrics["steps"]
    # images by reference: the prompt names the saved view files, no inline image data
    refs = [b["ref"] for b in records[0]["prompt"]["blocks"] if b["type"] == "image"]
    assert refs and all((d / r).exists() for r in refs)
    from mcap.reader import make_reader

    with open(d / "log.mcap", "rb") as f:
        topics = {ch.topic for _, ch, _ in make_reader(f).iter_messages()}
    assert {"/pose/ground_truth", "/pose/estimate", "/camera/view_000", "/dialogue"} <= topics


def test_replay_reproduces_the_trajectory_with_zero_calls(offline_run, easy_episode, tmp_path):
    src = Path(offline_run.metrics["run_dir"])
    cfg = RunConfig.load(src).with_overrides({"mllm.backend": "replay", "mllm.replay_from": str(src)})
    out = EpisodeRunner(cfg, easy_episode, tmp_path / "replay").run()
    a = np.load(src / "trajectory.npz")["ground_truth"]
    b = np.load(tmp_path / "replay" / "trajectory.npz")["ground_truth"]
    assert a.shape == b.shape and np.array_equal(a, b)
    assert out.metrics["api_calls"] == 0 and out.metrics["sr"] == offline_run.metrics["sr"]


def test_a_re_run_on_the_runs_answers_and_moves_walks_the_same_waypoints(offline_run, easy_episode, tmp_path):
    """How a validation re-runs a robot run: answers in sequence and the run's own waypoints, carried into the
    re-run's odometry frame. On another robot (weaker motors, a payload) the waypoints are the run's."""
    from talk2escape.mission.map_frame import recorded_moves, repeat_move

    src = Path(offline_run.metrics["run_dir"])
    moves = recorded_moves(src)
    assert moves and all(len(m["from"]) == 3 for m in moves)
    origin = moves[0]["from"]
    # the same origin leaves a move where it was; an origin turned by 90 degrees turns it about the origin
    assert np.allclose(repeat_move(moves[-1], origin, origin)[0], moves[-1]["goal"])
    turned, _ = repeat_move(moves[-1], origin, [origin[0], origin[1], origin[2] + np.pi / 2])
    d0, d1 = np.subtract(moves[-1]["goal"], origin[:2]), np.subtract(turned, origin[:2])
    assert np.isclose(np.linalg.norm(d0), np.linalg.norm(d1)) and abs(np.dot(d0, d1)) < 1e-6
    cfg = RunConfig.load(src).with_overrides({
        "mllm.backend": "replay", "mllm.replay_from": str(src), "mllm.replay_order": "sequence",
        "navigation.replay_moves_from": str(src), "robot.motor_strength": 0.9, "robot.payload_mass_kg": 1.0})
    out = EpisodeRunner(cfg, easy_episode, tmp_path / "again").run()
    rec = [json.loads(line) for line in (src / "transcript.jsonl").read_text().splitlines()]
    again = [json.loads(line) for line in (tmp_path / "again" / "transcript.jsonl").read_text().splitlines()]
    assert len(again) == len(rec) and out.metrics["stop_called"] == offline_run.metrics["stop_called"]
    walked = [b for a, b in zip(rec, again) if a["waypoint"]]
    assert len(walked) == len(moves)
    new_origin = walked[0]["waypoint"]["from_odom"]
    for move, b in zip(moves, walked):
        wp = b["waypoint"]
        assert wp["replayed_move"]
        began = repeat_move({"goal": move["from"][:2]}, origin, new_origin)[0]
        # a step that begins where the recorded one did walks its waypoint; one that begins elsewhere walks
        # from where the robot stands, through the free space it sees, toward the same waypoint
        assert wp["replanned"] == bool(np.linalg.norm(began - wp["from_odom"][:2]) > 0.5)
        if wp["replanned"]:
            assert np.allclose(wp["path_odom"][0], wp["from_odom"][:2])
        else:
            assert np.allclose(wp["odom_xy"], repeat_move(move, origin, new_origin)[0])
    # the same simulator from the same start: the frames coincide, so the waypoints are the recorded ones
    assert np.allclose(new_origin, origin, atol=0.05)
    assert np.allclose([b["waypoint"]["odom_xy"] for b in walked], [m["goal"] for m in moves], atol=0.1)


def test_openai_server_with_bad_answers_never_crashes_and_keys_stay_out(easy_episode, tmp_path, monkeypatch):
    secret = "sk-test-" + "9f8e7d6c5b4a" * 3
    monkeypatch.setenv("OPENAI_API_KEY", secret)
    good = {"reasoning": "The wardrobe is ahead.", "view": 0, "u": 0.39, "v": 0.57}
    script = [
        Reply.text('Sure! {"reasoning": "go", "view": 0, "u": 0.4,'),  # step 0: malformed JSON -> re-ask
        Reply.json({"reasoning": "x", "view": 0, "u": 1.7, "v": 0.5}),  # out of range -> re-ask
        Reply.json(good),  # third attempt is good
        Reply.timeout(delay_s=2.5),  # step 1: timeout, HTTP 500, HTTP 500 -> fallback (hold)
        Reply.error(500),
        Reply.raw("<html>502 bad gateway</html>", status=502),
        Reply.json({"reasoning": "I am in front of the wardrobe.", "stop": True}),  # step 2: stop
    ]
    with ScriptedServer(script) as srv:
        cfg = RunConfig().with_overrides({
            "mllm.backend": "openai", "mllm.model": "test-model", "mllm.base_url": srv.url,
            "mllm.api_key_env": "OPENAI_API_KEY", "mllm.timeout_s": 1.0, "mllm.max_reasks": 2,
            "navigation.max_steps": 5})
        out = EpisodeRunner(cfg, easy_episode, tmp_path / "openai").run()
        requests = srv.chat_requests
    m = out.metrics
    assert m["steps"] == 3 and m["stop_called"] and m["fallbacks"] == 1
    assert len(requests) == 7 and m["mllm_calls"] == 7
    # the re-ask quoted the error back to the model
    assert "invalid" in requests[1].full_text().lower() and '"u"' in requests[2].full_text()
    # the real client sent the four views as images
    assert len(requests[0].image_urls()) == 4
    # the episode still walked to the goal after the fallback step
    assert m["sr"] == 1.0
    # no file of the run folder contains the key
    for f in (tmp_path / "openai").rglob("*"):
        if f.is_file():
            assert secret.encode() not in f.read_bytes(), f
    # ... and the request did carry it (so the test would see a leak)
    assert any(secret in (r.headers.get("authorization") or "") for r in requests)
