"""The episode runner's fall bookkeeping: falls, recoveries, time lost, and when a fall ends it."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from talk2escape.mission.episode import FALL_GIVE_UP_S, EpisodeRunner


def _runner(recovery: bool):
    loco = SimpleNamespace(mode="balance", fall_recovery=recovery, recovery_failed=False, command=np.zeros(3))
    tracker = SimpleNamespace(status=SimpleNamespace(value="active"), obstacle_distance=1.0)
    r = SimpleNamespace(stack=SimpleNamespace(loco=loco, tracker=tracker), fell=False, fall_info=None, falls=0,
                        recoveries=0, fall_time_lost=0.0, fall_log=[], _down_since=None)
    return r, loco


def _gt(z: float, roll: float = 0.0):
    return SimpleNamespace(pos=np.array([0.0, 0.0, z]), rpy=np.array([roll, 0.0, 0.0]))


def test_a_recovered_fall_is_counted_and_the_episode_goes_on():
    r, loco = _runner(recovery=True)
    EpisodeRunner._watch_falls(r, 1.0, _gt(0.27))
    assert r.falls == 0
    loco.mode = "fallen"
    EpisodeRunner._watch_falls(r, 2.0, _gt(0.06, roll=3.1))
    loco.mode = "stand_up"
    EpisodeRunner._watch_falls(r, 6.0, _gt(0.2))  # upright again but not balancing yet
    assert r.falls == 1 and r.recoveries == 0 and not r.fell
    loco.mode = "balance"
    EpisodeRunner._watch_falls(r, 6.5, _gt(0.26))
    assert r.recoveries == 1 and not r.fell and abs(r.fall_time_lost - 4.5) < 1e-9
    assert r.fall_log[0]["recovered"] and r.fall_info["time"] == 2.0


def test_a_fall_ends_the_episode_without_recovery_or_when_it_fails_or_lasts():
    r, _ = _runner(recovery=False)
    EpisodeRunner._watch_falls(r, 2.0, _gt(0.06, roll=3.1))
    assert r.fell and r.falls == 1
    r, loco = _runner(recovery=True)
    EpisodeRunner._watch_falls(r, 2.0, _gt(0.06, roll=3.1))
    assert not r.fell
    loco.recovery_failed = True
    EpisodeRunner._watch_falls(r, 9.0, _gt(0.06, roll=3.1))
    assert r.fell and r.recoveries == 0
    r, loco = _runner(recovery=True)
    EpisodeRunner._watch_falls(r, 2.0, _gt(0.06, roll=3.1))
    EpisodeRunner._watch_falls(r, 2.0 + FALL_GIVE_UP_S + 0.1, _gt(0.06, roll=3.1))
    assert r.fell


def test_the_loops_fall_check_fires_only_for_a_fall_that_ends_the_episode():
    r, loco = _runner(recovery=True)
    r.robot = SimpleNamespace(time=2.0, ground_truth=lambda: _gt(0.06, roll=3.1))
    r._watch_falls = lambda t, gt: EpisodeRunner._watch_falls(r, t, gt)
    assert EpisodeRunner._fall_check(r) is None  # down, but getting up: the episode goes on
    loco.recovery_failed = True
    info = EpisodeRunner._fall_check(r)
    assert info is not None and info["time"] == 2.0 and r.fell


def test_a_deployments_falls_are_counted_from_the_bridges_truth_by_the_simulators_rule():
    """A validation campaign's measured falls: the bridge's truth within the mission (the lie-down and stand-up
    around it are not falls), each time the trunk goes down counted once, as the re-simulation counts them."""
    from talk2escape.mission.episode import FALL_HEIGHT
    from talk2escape.validation.campaign import falls_in_truth

    def row(t, z, pitch=0.0):
        return {"t": t, "pos": [0.0, 0.0, z], "rpy": [0.0, pitch, 0.0]}

    standing, low = 0.28, FALL_HEIGHT - 0.01
    rows = ([row(t, low) for t in (0.0, 0.5)] + [row(1.0 + 0.1 * k, standing) for k in range(10)]
            + [row(2.0, low), row(2.1, low), row(2.2, standing), row(2.3, standing, pitch=0.9), row(2.4, standing)]
            + [row(9.0, low)])
    assert falls_in_truth(rows, 1.0, 8.0) == 2  # one dip below the height, one tilt; not the lying at the ends
    assert falls_in_truth(rows, 0.0, 10.0) == 4
    assert falls_in_truth(rows, 1.0, 1.9) == 0
