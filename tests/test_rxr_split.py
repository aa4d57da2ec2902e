"""The shipped rxr_val_unseen split: 260 RxR-like episodes on unseen houses, fine-grained instructions.

Built by ``t2e data build --preset rxr-like --scenes 52 --first-seed 3000 --episodes 260 --split
rxr_val_unseen --out talk2escape/assets/episodes/rxr_val_unseen``.
"""

from __future__ import annotations

import os
import re

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from talk2escape.navigation.episodes import (  # noqa: E402
    SHIPPED_SPLITS,
    gt_path_for,
    habitat_to_ours,
    load_episodes,
    load_gt,
    shipped_split_path,
)
from talk2escape.navigation.geodesic import inflate  # noqa: E402
from talk2escape.sim.worlds.dataset import instruction_stats, scene_tools  # noqa: E402
from talk2escape.sim.worlds.house import generate_layout  # noqa: E402
from talk2escape.sim.worlds.instructions import describe  # noqa: E402
from talk2escape.sim.worlds.occupancy import rasterize  # noqa: E402

SPLIT = "rxr_val_unseen"
FIRST_SEED, HOUSES, PER_HOUSE = 3000, 52, 5
# house seeds that are development or tuning data (docs/dialogue.md, "Development data and held-out houses";
# tests/test_worlds.py uses 0, 2, 5 and 7): the split must not reuse any of them
DEV_SEEDS = set(range(0, 8)) | set(range(100, 120)) | set(range(700, 704)) | set(range(910, 914)) | \
    set(range(980, 984)) | set(range(990, 994)) | set(range(1000, 1004)) | set(range(2000, 2004))
MAX_GAP_M = 4.5  # every stretch of the reference path between two mentions (landmark, doorway, turn) is shorter
METRES_PER_NOUN = 3.0  # and the text names at least one landmark noun per 3 m of path, on average per episode
NOUNS = re.compile(r"\b(sofa|bed|TV|fridge|bookshelf|wardrobe|bathtub|desk|toilet|plant|table|counter|painting|"
                   r"lamp|sink|stove|cabinet|mirror|nightstand|rug|doorway|door)\b")

EPS = load_episodes(SPLIT)
GT = load_gt(gt_path_for(shipped_split_path(SPLIT)))


def _seed(scene_id: str) -> int:
    return int(scene_id.rsplit("_s", 1)[1])


def test_split_is_shipped_and_selectable():
    assert SPLIT in SHIPPED_SPLITS
    folder = shipped_split_path(SPLIT).parent
    assert {p.name for p in folder.iterdir()} >= {f"{SPLIT}.json.gz", f"{SPLIT}_gt.json.gz", "config.yaml"}
    assert len(EPS) == 260
    assert len({str(e.episode_id) for e in EPS}) == 260
    assert {str(e.episode_id) for e in EPS} == set(GT)
    assert {e.info["preset"] for e in EPS} == {"rxr-like"}


def test_houses_are_unseen():
    seeds = {_seed(e.scene_id) for e in EPS}
    assert seeds == set(range(FIRST_SEED, FIRST_SEED + HOUSES))
    others = {e.scene_id for name in SHIPPED_SPLITS if name != SPLIT for e in load_episodes(name)}
    assert others and not {e.scene_id for e in EPS} & others
    assert not seeds & DEV_SEEDS


def test_every_episode_is_reachable_along_its_reference():
    for seed in sorted({_seed(e.scene_id) for e in EPS}):
        t = scene_tools(seed)
        # string-pulled legs graze the inflated obstacles (as in tests/test_episodes.py): check the gt
        # locations against a robot radius 1 cm smaller than the planning radius
        slim = inflate(rasterize(t.layout), 0.24)
        for e in (e for e in EPS if _seed(e.scene_id) == seed):
            locs = habitat_to_ours(np.array(GT[str(e.episode_id)]["locations"]))[:, :2]
            start, goal = e.start_ours[:2], e.goal_ours[:2]
            assert np.linalg.norm(locs[0] - start) < 1e-3 and np.linalg.norm(locs[-1] - goal) < 1e-3
            assert t.gm.grid.is_free(start) and t.gm.grid.is_free(goal) and t.gm.reachable(start, goal)
            assert np.all(slim.is_free(locs)), e.episode_id
            assert np.all(np.linalg.norm(np.diff(locs, axis=0), axis=1) <= 0.25 + 1e-3)
            assert 10.0 <= e.geodesic_distance <= 29.0 and np.isfinite(e.geodesic_distance)
    # the stored distance is the map's, for one house per ten
    for e in EPS[::50]:
        t = scene_tools(_seed(e.scene_id))
        assert abs(t.gm.distance(e.start_ours[:2], e.goal_ours[:2]) - e.geodesic_distance) < 2e-3


def test_instructions_are_two_to_three_times_r2r_length():
    rxr, r2r = instruction_stats(EPS), instruction_stats(load_episodes("val_unseen"))
    assert 2.0 <= rxr["words_mean"] / r2r["words_mean"] <= 3.0, (rxr, r2r)
    assert rxr["words_per_metre"] > 1.5 * r2r["words_per_metre"]
    assert rxr["path_length_mean"] > r2r["path_length_mean"]


def test_a_landmark_or_turn_every_few_metres_grounded_in_the_house():
    spacing = []
    for e in EPS:
        length = e.info["path_length"]
        assert len(NOUNS.findall(e.text)) >= length / METRES_PER_NOUN, e.episode_id
        marks = e.info["mentions"]
        at = [m["at_m"] for m in marks]
        assert at == sorted(at) and at[0] == 0.0 and abs(at[-1] - length) < 0.3, e.episode_id
        assert max(np.diff(at)) <= MAX_GAP_M, (e.episode_id, at)
        spacing.append(length / (len(marks) - 1))
    assert np.mean(spacing) <= 2.5
    # every mention is in the text and names something of the house near the path where it is met
    for seed in sorted({_seed(e.scene_id) for e in EPS}):
        layout = generate_layout(seed)
        furniture = {f.uid: f for f in layout.furniture}
        doors = {d.uid: d for d in layout.doors}
        for e in (e for e in EPS if _seed(e.scene_id) == seed):
            text = e.text.lower()
            locs = habitat_to_ours(np.array(GT[str(e.episode_id)]["locations"]))[:, :2]
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(locs, axis=0), axis=1))])
            rooms = {r.id for p in locs[::2] if (r := layout.room_at(*p)) is not None}
            for m in e.info["mentions"]:
                assert m["words"].lower() in text, (e.episode_id, m)
                p = locs[int(np.argmin(np.abs(arc - m["at_m"])))]
                if m["kind"] == "start" and m["uid"] is not None:  # what the start pose faces, in its room
                    f = furniture[m["uid"]]
                    assert describe(f) in m["words"] and f.room == e.info["start_room"], (e.episode_id, m)
                elif m["kind"] in ("landmark", "goal"):
                    f = furniture[m["uid"]]
                    assert describe(f) in m["words"] and f.room in rooms, (e.episode_id, m)
                    assert np.hypot(f.x - p[0], f.y - p[1]) < 8.0, (e.episode_id, m)
                elif m["kind"] in ("door", "doorway") and m["uid"] is not None:
                    d = doors[m["uid"]]
                    assert set(d.rooms) & rooms, (e.episode_id, m)
                    assert np.hypot(d.position[0] - p[0], d.position[1] - p[1]) < (1.0 if m["kind"] == "door" else 8.0)
            assert e.info["mentions"][-1]["uid"] == e.info["goal_object"]["uid"]


def test_build_command_regenerates_the_shipped_episodes(tmp_path):
    from talk2escape.cli.data import app

    runner = CliRunner()
    shipped = {str(e.episode_id): e for e in EPS}
    # the split's first two houses, with the split's own command and numbering
    out = tmp_path / "a"
    res = runner.invoke(app, ["build", "--preset", "rxr-like", "--scenes", "2", "--first-seed", str(FIRST_SEED),
                              "--episodes", str(2 * PER_HOUSE), "--split", SPLIT, "--out", str(out)])
    assert res.exit_code == 0, res.output
    again = load_episodes(out / f"{SPLIT}.json.gz")
    gt = load_gt(out / f"{SPLIT}_gt.json.gz")
    assert len(again) == 2 * PER_HOUSE
    for e in again:
        assert e.model_dump() == shipped[str(e.episode_id)].model_dump()
        assert gt[str(e.episode_id)] == GT[str(e.episode_id)]
    # the last house alone: the same episodes, numbered from 1
    out = tmp_path / "b"
    last = FIRST_SEED + HOUSES - 1
    res = runner.invoke(app, ["build", "--preset", "rxr-like", "--scenes", "1", "--first-seed", str(last),
                              "--episodes", str(PER_HOUSE), "--split", SPLIT, "--out", str(out)])
    assert res.exit_code == 0, res.output
    tail = [e for e in EPS if _seed(e.scene_id) == last]
    again = load_episodes(out / f"{SPLIT}.json.gz")
    gt = load_gt(out / f"{SPLIT}_gt.json.gz")
    assert len(again) == len(tail) == PER_HOUSE
    for a, b in zip(again, tail):
        da, db = a.model_dump(), b.model_dump()
        for k in ("episode_id", "trajectory_id"):
            da.pop(k), db.pop(k)
        assert da == db
        assert gt[str(a.episode_id)] == GT[str(b.episode_id)]
