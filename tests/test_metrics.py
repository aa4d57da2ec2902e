"""VLN-CE metrics on hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from talk2escape.navigation.metrics import aggregate, dtw, episode_metrics, ndtw, spl


def _line(n: int, step: float = 0.5, offset: float = 0.0) -> np.ndarray:
    return np.stack([np.arange(n) * step, np.full(n, offset)], axis=1)


def test_ndtw_identical_path_is_one():
    ref = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 2.0], [3.5, 2.0]])
    assert ndtw(ref, ref) == 1.0
    assert dtw(ref, ref) == 0.0


@pytest.mark.parametrize("d", [0.3, 1.0, 2.5])
def test_ndtw_constant_offset_closed_form(d):
    # straight reference, the path is the same points shifted sideways by d: each point is matched to
    # its twin (any other alignment adds steps that each cost >= d), so DTW = |R| d, nDTW = exp(-d / 3)
    ref = _line(20)
    path = _line(20, offset=d)
    assert dtw(path, ref) == pytest.approx(20 * d)
    assert ndtw(path, ref) == pytest.approx(math.exp(-d / 3.0))
    assert ndtw(path, ref, threshold=1.5) == pytest.approx(math.exp(-d / 1.5))


def test_dtw_small_case_by_hand():
    # cost matrix [[0, .5, 1], [1, .5, 0]]: best warping (0,0)->(0,1)->(1,2) = 0 + .5 + 0
    p = [[0.0, 0.0], [1.0, 0.0]]
    r = [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]
    assert dtw(p, r) == pytest.approx(0.5)
    assert ndtw(p, r) == pytest.approx(math.exp(-0.5 / 9.0))
    # DTW is not symmetric in the normalisation: |R| is the reference length
    assert ndtw(r, p) == pytest.approx(math.exp(-0.5 / 6.0))


def test_dtw_is_exact_not_approximate():
    # brute-force DP on a random case vs the implementation
    rng = np.random.default_rng(3)
    p, r = rng.normal(size=(7, 2)), rng.normal(size=(5, 2))
    c = np.linalg.norm(p[:, None] - r[None], axis=2)
    acc = np.full((8, 6), np.inf)
    acc[0, 0] = 0
    for i in range(1, 8):
        for j in range(1, 6):
            acc[i, j] = c[i - 1, j - 1] + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    assert dtw(p, r) == pytest.approx(acc[7, 5], rel=1e-12)


def test_spl_cases():
    assert spl(True, 5.0, 10.0) == pytest.approx(0.5)  # path twice the shortest
    assert spl(True, 5.0, 5.0) == 1.0
    assert spl(True, 5.0, 4.0) == 1.0  # shorter than the geodesic (stopped early within the radius)
    assert spl(False, 5.0, 5.0) == 0.0
    with pytest.raises(ValueError):
        spl(True, -1.0, 2.0)


def test_spl_twice_the_shortest_through_episode_metrics():
    goal = np.array([10.0, 0.0])
    # d0 = 10 m; the path goes 5 m up, 10 m across and 5 m down: 20 m, twice the shortest
    traj = np.array([[0.0, 0.0], [0.0, 5.0], [10.0, 5.0], [10.0, 0.0]])
    m = episode_metrics(traj, [[0, 0], [10, 0]], goal, lambda p: float(np.linalg.norm(p - goal)))
    assert m.tl == pytest.approx(20.0)
    assert m.d0 == pytest.approx(10.0)
    assert m.sr == 1.0 and m.spl == pytest.approx(0.5)
    assert m.ne == pytest.approx(0.0)


def test_osr_true_while_sr_false():
    goal = np.array([6.0, 0.0])
    traj = np.array([[0.0, 0.0], [3.0, 0.0], [5.5, 0.0], [5.5, 6.0], [2.0, 8.0]])  # passes 0.5 m from it
    geo = lambda p: float(np.linalg.norm(np.asarray(p) - goal))  # noqa: E731
    m = episode_metrics(traj, [[0, 0], [6, 0]], goal, geo, interventions=2, reasoning_steps=8)
    assert m.osr == 1.0
    assert m.sr == 0.0 and m.spl == 0.0 and m.sdtw == 0.0
    assert m.ne == pytest.approx(math.hypot(4.0, 8.0))
    assert m.count == 2 and m.rate == pytest.approx(0.25)


def test_success_needs_stop_and_uses_geodesic_not_euclidean():
    goal = np.array([1.0, 0.0])
    traj = np.array([[0.0, 5.0], [1.0, 1.0]])
    euclid = lambda p: float(np.linalg.norm(np.asarray(p) - goal))  # noqa: E731
    assert episode_metrics(traj, traj, goal, euclid, stop_called=True).sr == 1.0
    m = episode_metrics(traj, traj, goal, euclid, stop_called=False)
    assert m.sr == 0.0 and m.osr == 1.0
    # a wall in between: the geodesic is long although the point is 1 m away
    walled = lambda p: 7.0 if np.linalg.norm(np.asarray(p) - goal) < 2 else 9.0  # noqa: E731
    m = episode_metrics(traj, traj, goal, walled)
    assert m.ne == 7.0 and m.sr == 0.0 and m.osr == 0.0


def test_precomputed_distances_and_sampling_invariance():
    goal = np.array([8.0, 0.0])
    ref = _line(33, 0.25)  # 0 .. 8 m
    coarse = np.array([[0.0, 0.4], [4.0, 0.4], [8.0, 0.4]])
    fine = np.stack([np.linspace(0, 8, 81), np.full(81, 0.4)], axis=1)
    d_c = np.linalg.norm(coarse - goal, axis=1)
    m1 = episode_metrics(coarse, ref, goal, d_c)
    m2 = episode_metrics(fine, ref, goal, lambda p: float(np.linalg.norm(p - goal)))
    assert m1.ndtw == pytest.approx(m2.ndtw, rel=1e-6)
    assert m1.ndtw == pytest.approx(math.exp(-0.4 / 3.0), rel=1e-6)
    with pytest.raises(ValueError):
        episode_metrics(coarse, ref, goal, d_c[:2])
    agg = aggregate([m1, m2])
    assert agg["episodes"] == 2 and agg["sr"] == 1.0


def test_metrics_for_a_default_episode_following_its_reference():
    from talk2escape.navigation.episodes import gt_path_for, load_default_episodes, load_gt, default_dataset_path
    from talk2escape.navigation.metrics import metrics_for_episode
    from talk2escape.sim.worlds import world_for_scene

    ep = load_default_episodes()[0]
    gt = load_gt(gt_path_for(default_dataset_path()))
    gm = world_for_scene(ep.scene_id).geodesic()
    goal = ep.goal_ours[:2]
    follow = ep.reference_path_ours[:, :2]
    m = metrics_for_episode(ep, follow, lambda p: gm.distance(p, goal), gt=gt)
    assert m.sr == 1.0 and m.ne < 1e-3 and m.spl == pytest.approx(1.0, abs=1e-3) and m.ndtw > 0.99
    # stopping at the look-alike room's twin landmark fails
    if ep.info.get("aliased"):
        from talk2escape.navigation.episodes import habitat_to_ours

        trap = habitat_to_ours(ep.info["distractor_position"])[:2]
        wrong = np.vstack([gm.path(follow[0], trap)])
        m2 = metrics_for_episode(ep, wrong, lambda p: gm.distance(p, goal), gt=gt)
        assert m2.sr == 0.0 and m2.ne > 3.0 and m2.ndtw < m.ndtw
