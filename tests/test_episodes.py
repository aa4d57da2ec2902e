"""R2R-CE episode files, the habitat <-> MuJoCo frame conversion, generated datasets and ``t2e data``."""

from __future__ import annotations

import gzip
import json
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from talk2escape.config import WorldConfig  # noqa: E402
from talk2escape.navigation.episodes import (  # noqa: E402
    Episode,
    EpisodeFormatError,
    UnknownSceneError,
    default_dataset_path,
    gt_path_for,
    habitat_rotation_to_ours,
    habitat_rotation_to_yaw,
    habitat_to_ours,
    load_default_episodes,
    load_episodes,
    load_gt,
    ours_rotation_to_habitat,
    ours_to_habitat,
    save_episodes,
    scene_world_config,
    yaw_to_habitat_rotation,
)
from talk2escape.navigation.geodesic import inflate, line_of_sight  # noqa: E402
from talk2escape.sim.worlds.dataset import build_dataset, build_default, scene_tools, visible  # noqa: E402
from talk2escape.sim.worlds.occupancy import rasterize  # noqa: E402

FOREIGN = {
    "episodes": [{
        "episode_id": 4991, "trajectory_id": 3259, "scene_id": "mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb",
        "start_position": [-1.2, 0.17, 3.9], "start_rotation": [0.0, 0.7071068, 0.0, 0.7071068],
        "info": {"geodesic_distance": 7.81},
        "goals": [{"position": [2.1, 0.17, -1.4], "radius": 3.0}],
        "instruction": {"instruction_text": "Walk past the couch and stop at the stairs.",
                        "instruction_tokens": [2384, 1628, 2300]},
        "reference_path": [[-1.2, 0.17, 3.9], [0.3, 0.17, 1.2], [2.1, 0.17, -1.4]],
    }],
    "instruction_vocab": {"word_list": ["walk", "past"]},
}


# ---- frames -------------------------------------------------------------------------------------

def test_position_convention_and_round_trip():
    assert np.allclose(habitat_to_ours([1.0, 0.5, -2.0]), [1.0, 2.0, 0.5])  # -z forward is our +y
    assert np.allclose(ours_to_habitat([1.0, 2.0, 0.5]), [1.0, 0.5, -2.0])
    assert np.allclose(ours_to_habitat([3.0, 4.0]), [3.0, 0.0, -4.0])  # floor points: z = 0
    p = np.random.default_rng(0).normal(size=(50, 3))
    assert np.allclose(habitat_to_ours(ours_to_habitat(p)), p)
    assert np.allclose(ours_to_habitat(habitat_to_ours(p)), p)


def test_rotation_convention_and_round_trip():
    # habitat's unrotated agent looks along -z_h = our +y: yaw pi/2
    assert habitat_rotation_to_yaw([0, 0, 0, 1]) == pytest.approx(math.pi / 2)
    for yaw in np.linspace(-3.1, 3.1, 13):
        q = yaw_to_habitat_rotation(yaw)
        assert habitat_rotation_to_yaw(q) == pytest.approx(yaw, abs=1e-9)
        # the full body rotation: a pure yaw about our +z
        r = Rotation.from_quat(habitat_rotation_to_ours(q))
        assert np.allclose(r.apply([1, 0, 0]), [math.cos(yaw), math.sin(yaw), 0], atol=1e-9)
        assert np.allclose(r.apply([0, 0, 1]), [0, 0, 1], atol=1e-9)
    qs = Rotation.random(20, random_state=1).as_quat()
    for q in qs:
        back = ours_rotation_to_habitat(habitat_rotation_to_ours(q))
        assert abs(abs(np.dot(back, q)) - 1) < 1e-9  # same rotation (q and -q)


# ---- files --------------------------------------------------------------------------------------

def _episode(i: int) -> Episode:
    return Episode.from_ours(i, "t2e/house_s0002", [1.0, 2.0], 0.3, [6.0, 2.5], [[1, 2], [4, 2.2], [6, 2.5]],
                             "Walk ahead and stop by the sofa.", 5.1, info={"kind": "normal"})


def test_r2r_ce_round_trip_is_exact(tmp_path):
    eps = [_episode(1), _episode(2)]
    gt = {"1": {"locations": [[1.0, 0.0, -2.0], [6.0, 0.0, -2.5]]}, "2": {"locations": [[1.0, 0.0, -2.0]]}}
    path = save_episodes(tmp_path / "val.json.gz", eps, gt=gt)
    raw = json.loads(gzip.decompress(path.read_bytes()))
    e0 = raw["episodes"][0]
    assert set(e0) >= {"episode_id", "trajectory_id", "scene_id", "start_position", "start_rotation", "goals",
                       "reference_path", "instruction", "info"}
    assert e0["goals"][0]["radius"] == 3.0 and "instruction_text" in e0["instruction"]
    assert e0["info"]["geodesic_distance"] == 5.1
    back = load_episodes(path)
    assert [e.model_dump() for e in back] == [e.model_dump() for e in eps]
    assert np.allclose(back[0].start_ours, [1.0, 2.0, 0.0]) and back[0].start_yaw == pytest.approx(0.3, abs=1e-6)
    assert np.allclose(back[0].goal_ours, [6.0, 2.5, 0.0])
    assert load_gt(gt_path_for(path)) == gt
    # deterministic bytes: writing again gives the same file
    again = save_episodes(tmp_path / "again.json.gz", back, gt=gt)
    assert again.read_bytes() == path.read_bytes()


def test_foreign_r2r_ce_file_loads_but_its_scene_is_refused(tmp_path):
    f = tmp_path / "val_unseen.json.gz"
    f.write_bytes(gzip.compress(json.dumps(FOREIGN).encode()))
    (ep,) = load_episodes(f)
    assert ep.episode_id == 4991 and ep.goals[0].radius == 3.0
    assert ep.instruction.instruction_tokens == [2384, 1628, 2300]  # extra fields survive
    assert ep.geodesic_distance == pytest.approx(7.81)
    assert np.allclose(ep.start_ours, [-1.2, -3.9, 0.17])
    with pytest.raises(UnknownSceneError, match="zsNo4HB9uLZ"):
        ep.world_config()
    out = save_episodes(tmp_path / "copy.json", [ep])
    assert json.loads(out.read_text())["episodes"][0] == FOREIGN["episodes"][0]


def test_bad_files_name_the_file_and_field(tmp_path):
    bad = json.loads(json.dumps(FOREIGN))
    del bad["episodes"][0]["goals"]
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(bad))
    with pytest.raises(EpisodeFormatError, match=r"bad\.json.*episodes\[0\][\s\S]*goals"):
        load_episodes(f)
    bad = json.loads(json.dumps(FOREIGN))
    bad["episodes"][0]["start_rotation"] = [0, 2, 0, 0]
    f.write_text(json.dumps(bad))
    with pytest.raises(EpisodeFormatError, match="start_rotation"):
        load_episodes(f)
    f.write_text("{not json")
    with pytest.raises(EpisodeFormatError, match="not valid"):
        load_episodes(f)
    with pytest.raises(EpisodeFormatError, match="no such"):
        load_episodes(tmp_path / "missing.json.gz")


def test_scene_ids():
    assert scene_world_config("t2e/house_s0007") == WorldConfig(name="house", seed=7)
    with pytest.raises(UnknownSceneError):
        scene_world_config("house_7")


# ---- generated datasets -------------------------------------------------------------------------

def test_default_dataset_is_shipped_deterministic_and_has_the_needed_kinds(tmp_path):
    eps = load_default_episodes()
    assert 10 <= len(eps) <= 20
    rebuilt = build_default(tmp_path)
    assert rebuilt.read_bytes() == default_dataset_path().read_bytes()
    assert gt_path_for(rebuilt).read_bytes() == gt_path_for(default_dataset_path()).read_bytes()
    assert (tmp_path / "config.yaml").exists()
    aliased = [e for e in eps if e.info.get("aliased")]
    easy = [e for e in eps if e.info.get("kind") == "easy"]
    assert len(aliased) >= 2 and len(easy) >= 2
    for e in aliased:
        # the goal is in the second look-alike room; the trap room's twin landmark is closer
        assert e.info["distractor_room"] != e.info["goal_object"]["room"]
        assert e.info["distractor_geodesic_distance"] < e.geodesic_distance
        assert "second" in e.text or "third" in e.text
    for e in easy:
        t = scene_tools(e.world_config().seed)
        obj = next(f for f in t.layout.furniture if f.uid == e.info["goal_object"]["uid"])
        assert 4.0 <= math.hypot(obj.x - e.start_ours[0], obj.y - e.start_ours[1]) <= 8.0
        assert visible(t, e.start_ours[:2], obj)
    for e in eps:
        n_sent = e.text.count(". ") + 1
        assert 2 <= n_sent <= 4, e.text


def _check_paths(path):
    eps = load_episodes(path)
    gt = load_gt(gt_path_for(path))
    for e in eps:
        t = scene_tools(e.world_config().seed)
        grid = t.gm.grid
        slim = inflate(rasterize(t.layout), 0.24)
        locs = habitat_to_ours(np.array(gt[str(e.episode_id)]["locations"]))[:, :2]
        ref = e.reference_path_ours[:, :2]
        start, goal = e.start_ours[:2], e.goal_ours[:2]
        for p in (locs, ref):
            assert np.linalg.norm(p[0] - start) < 1e-3 and np.linalg.norm(p[-1] - goal) < 1e-3
        assert np.all(grid.is_free(locs)), f"episode {e.episode_id}: gt location in collision"
        assert np.all(np.linalg.norm(np.diff(locs, axis=0), axis=1) <= 0.25 + 1e-3)
        # reference nodes are stored to 0.1 mm, and string-pulled legs graze the inflated obstacles: check
        # the straight legs against a robot radius 1 cm smaller than the planning radius
        assert all(line_of_sight(slim, a, b) for a, b in zip(ref[:-1], ref[1:])), e.episode_id
        # the stored geodesic distance is the one the map computes, and never below the straight line
        assert e.geodesic_distance == pytest.approx(t.gm.distance(start, goal), abs=2e-3)
        assert e.geodesic_distance >= np.linalg.norm(goal - start) - 1e-3
        assert e.goals[0].radius == 3.0
    return eps


def test_default_reference_paths_are_collision_free_and_join_start_and_goal():
    _check_paths(default_dataset_path())


def test_presets_lengths(tmp_path):
    r2r = _check_paths(build_dataset(tmp_path / "r2r", "r2r-like", [2], 4, n_easy=0, n_aliased=0))
    assert all(6.0 <= e.geodesic_distance <= 14.0 for e in r2r)
    rxr = _check_paths(build_dataset(tmp_path / "rxr", "rxr-like", [5], 2))
    assert all(e.geodesic_distance >= 10.0 for e in rxr)
    assert np.mean([len(e.text) for e in rxr]) > np.mean([len(e.text) for e in r2r])
    assert (tmp_path / "rxr" / "config.yaml").exists()


# ---- CLI ----------------------------------------------------------------------------------------

def test_cli_build_and_show(tmp_path):
    from talk2escape.cli.data import app

    runner = CliRunner()
    out = tmp_path / "ds"
    res = runner.invoke(app, ["build", "--preset", "r2r-like", "--scenes", "1", "--episodes", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "val_unseen.json.gz").exists() and (out / "val_unseen_gt.json.gz").exists()
    assert (out / "config.yaml").exists()
    res = runner.invoke(app, ["show", "1", "--data", str(out / "val_unseen.json.gz"), "--out", str(tmp_path / "m" / "map.png")])
    assert res.exit_code == 0, res.output
    import cv2

    img = cv2.imread(str(tmp_path / "m" / "map.png"))
    assert img is not None and img.shape[0] > 300
    assert (img[..., 1] > 150).any()  # something green (the start) was drawn
    assert (tmp_path / "m" / "config.yaml").exists()
    res = runner.invoke(app, ["show", "999", "--data", str(out / "val_unseen.json.gz"), "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "999" in res.output
    res = runner.invoke(app, ["build", "--preset", "nope", "--out", str(tmp_path / "n")])
    assert res.exit_code == 2 and "nope" in res.output
    foreign = tmp_path / "f.json"
    foreign.write_text(json.dumps(FOREIGN))
    res = runner.invoke(app, ["show", "4991", "--data", str(foreign), "--out", str(tmp_path / "f.png")])
    assert res.exit_code == 2 and "zsNo4HB9uLZ" in res.output
