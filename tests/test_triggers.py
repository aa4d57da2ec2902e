import numpy as np
import pytest

from talk2escape.config import DialogueConfig, RunConfig
from talk2escape.dialogue.triggers import (
    DeviationTrigger,
    DialogueMonitor,
    HybridTrigger,
    PeriodicTrigger,
    RepeatTrigger,
    deviation_means,
    deviation_trigger,
    make_trigger,
    repeat_count,
    repeat_trigger,
)


# ---- repeat --------------------------------------------------------------------------------
def test_repeat_empty_and_first_steps():
    assert repeat_trigger([]) is False
    assert repeat_count([]) == 0
    assert repeat_trigger([(0.0, 0.0)]) is False  # the current pose counts once
    assert repeat_count([(0.0, 0.0)]) == 1
    assert repeat_trigger([(0.0, 0.0), (0.1, 0.0)]) is False  # 2 < 3
    assert repeat_trigger([(0.0, 0.0), (0.1, 0.0), (0.0, 0.1)]) is True  # tau = t counts: 3


def test_repeat_counts_current_pose_and_only_nearby_past():
    far = [(5.0, 5.0)] * 10
    assert repeat_trigger(far + [(0.0, 0.0)]) is False
    assert repeat_trigger([(0.0, 0.0), (3.0, 0.0), (0.2, 0.2), (3.0, 3.0), (0.1, -0.1)]) is True
    # only the *current* pose is the centre: an old cluster does not fire now
    assert repeat_trigger([(0.0, 0.0)] * 5 + [(4.0, 0.0)]) is False


def test_repeat_radius_is_strict():
    # exactly r away does not count
    pts = [(0.5, 0.0), (0.0, 0.5), (0.0, 0.0)]
    assert repeat_count(pts, r=0.5) == 1
    assert repeat_trigger(pts, r=0.5, n=3) is False
    pts = [(0.4999, 0.0), (0.0, -0.4999), (0.0, 0.0)]
    assert repeat_trigger(pts, r=0.5, n=3) is True


def test_repeat_uses_xy_only_with_n_by_3():
    # z differs a lot (e.g. a pose column of height / jumps); only x, y matter
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 5.0], [0.0, 0.1, -3.0]])
    assert repeat_trigger(pts) is True
    assert repeat_trigger(pts[:, :2]) is True
    # and x/y are really used: move one point away in y
    pts[1, 1] = 2.0
    assert repeat_trigger(pts) is False


def test_repeat_parameters():
    pts = [(0.0, 0.0), (0.8, 0.0), (0.0, 0.0)]
    assert repeat_trigger(pts, r=0.5, n=3) is False
    assert repeat_trigger(pts, r=1.0, n=3) is True
    assert repeat_trigger(pts, r=0.5, n=2) is True
    with pytest.raises(ValueError):
        repeat_trigger(np.zeros((3, 1)))


# ---- deviation -----------------------------------------------------------------------------
def test_deviation_needs_both_windows():
    assert deviation_trigger([]) is False
    assert deviation_trigger([1.0]) is False
    assert deviation_trigger([1.0, 2.0, 3.0]) is False  # 3 < 2k for k = 2, even though rising
    assert deviation_means([1.0, 2.0, 3.0], 2) is None
    assert deviation_trigger([1.0, 2.0, 3.0, 4.0]) is True  # (3+4)/2 > (1+2)/2
    assert deviation_means([1.0, 2.0, 3.0, 4.0], 2) == (1.5, 3.5)


def test_deviation_compares_window_means_not_single_steps():
    # last step fell, but the mean of the last 2 (4.4) is above the mean of the 2 before (4.1)
    assert deviation_trigger([4.0, 4.2, 4.9, 3.9]) is True
    # last step rose, but the window means fell (4.5 -> 3.6)
    assert deviation_trigger([5.0, 4.0, 3.0, 4.2]) is False
    # only the last 2k matter: an old rise is forgotten
    assert deviation_trigger([1.0, 9.0, 9.0, 8.0, 7.0, 6.0]) is False


def test_deviation_equal_means_do_not_fire_and_k_edges():
    assert deviation_trigger([2.0, 3.0, 3.0, 2.0]) is False  # 2.5 vs 2.5
    assert deviation_trigger([1.0, 1.5], k=1) is True
    assert deviation_trigger([1.5, 1.0], k=1) is False
    d = [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    assert deviation_trigger(d[:5], k=3) is False  # 5 < 6
    assert deviation_trigger(d, k=3) is True
    with pytest.raises(ValueError):
        deviation_trigger([1.0, 2.0], k=0)


# ---- plugins -------------------------------------------------------------------------------
def test_plugin_reasons_are_readable():
    rep = RepeatTrigger(0.5, 3).decide(2, [(0, 0), (0.1, 0), (0, 0.1)], [])
    assert rep.fire and rep.kind == "repeat"
    assert rep.reason == "visited within 0.5 m of here 3 times"
    dev = DeviationTrigger(2).decide(3, [], [4.0, 4.2, 4.5, 4.7])
    assert dev.fire and dev.reason == "mean goal distance rose from 4.1 to 4.6 m"
    early = DeviationTrigger(2).decide(2, [], [4.0, 4.2, 4.5])
    assert not early.fire and "need 4" in early.reason


def test_hybrid_reports_the_condition_that_fired():
    h = HybridTrigger(0.5, 3, 2)
    looping = [(0, 0), (0.1, 0), (0, 0.1)]
    d = h.decide(2, looping, [3.0, 3.0, 3.0])
    assert d.fire and d.kind == "repeat" and d.trigger == "hybrid"
    d = h.decide(3, [(0, 0), (1, 0), (2, 0), (3, 0)], [4.0, 4.0, 5.0, 5.0])
    assert d.fire and d.kind == "deviation"
    d = h.decide(3, [(0, 0), (1, 0), (2, 0), (3, 0)], [5.0, 5.0, 4.0, 4.0])
    assert not d.fire


def test_periodic_fires_at_5_10_15():
    p = PeriodicTrigger(5)
    fired = [t for t in range(21) if p.decide(t, [], []).fire]
    assert fired == [5, 10, 15, 20]


def test_make_trigger_from_names_and_configs():
    assert make_trigger("none").decide(0, [(0, 0)] * 5, [9, 9, 9, 10]).fire is False
    assert make_trigger(None).name == "deviation"  # the default
    assert make_trigger(RunConfig()).name == "deviation"
    t = make_trigger(DialogueConfig(trigger="repeat", repeat_radius=2.0, repeat_count=2))
    assert t.decide(1, [(0, 0), (1.5, 0)], []).fire is True
    t = make_trigger(DialogueConfig(trigger="periodic", periodic_every=3))
    assert [s for s in range(10) if t.decide(s, [], []).fire] == [3, 6, 9]
    answers = iter([(False, 0.5), (True, 1.25)])
    h = make_trigger("human", human_poll=lambda step: next(answers))
    first, second = h.decide(0, [], []), h.decide(1, [], [])
    assert (first.fire, second.fire) == (False, True)
    assert second.kind == "human" and second.latency_s == 1.25
    with pytest.raises(Exception):
        DialogueConfig(trigger="sometimes")


def test_monitor_counts_and_rate():
    m = DialogueMonitor(make_trigger("deviation"))
    dists = [5.0, 4.0, 3.0, 3.5, 4.5, 4.0]
    fired = [m.observe((float(i), 0.0, 0.3), d).fire for i, d in enumerate(dists)]
    # step 3: 3.25 vs 4.5 no; step 4: (3.5+4.5)/2=4.0 > (4+3)/2=3.5 yes; step 5: 4.25 > 3.25 yes
    assert fired == [False, False, False, False, True, True]
    assert m.count == 2 and m.fired_steps == [4, 5]
    assert m.rate == pytest.approx(2 / 6)
    assert m.positions[0] == (0.0, 0.0)


def test_dialogue_package_does_not_import_the_simulator():
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import talk2escape.dialogue.triggers, talk2escape.dialogue.oracle, talk2escape.navigation.assistance\n"
        "import talk2escape.dialogue.translator, talk2escape.dialogue.human\n"
        "print(sorted(m for m in sys.modules if m.startswith('talk2escape.sim') or m == 'mujoco'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_windows_start_again_at_each_question():
    from talk2escape.dialogue.triggers import DeviationTrigger, DialogueMonitor

    rising = [5.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0]  # walking away from the goal all along
    whole = DialogueMonitor(DeviationTrigger(2))
    fresh = DialogueMonitor(DeviationTrigger(2), since_question=True)
    for d in rising:
        whole.observe((0.0, 0.0), d)
        fresh.observe((0.0, 0.0), d)
    assert whole.fired_steps == [3, 4, 5, 6, 7]  # every step once the windows exist
    # after the question at step 3 the next needs two fresh windows: steps 3..6
    assert fresh.fired_steps == [3, 6]
