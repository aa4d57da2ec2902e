"""Point-to-point tracker on an ideal holonomic plant (the closed loop under MPC is in test_goto.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from talk2escape.config import TrackerConfig
from talk2escape.control.tracker import PointToPointTracker, TrackerStatus


def _integrate(pose, v, dt):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose + dt * np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


_clock = {"t": 0.0}  # one continuous time line per test, as on the robot


@pytest.fixture(autouse=True)
def _reset_clock():
    _clock["t"] = 0.0


def _run(tracker, pose, seconds, dt=0.002, until_arrived=True, on_tick=None):
    t0 = t = _clock["t"]
    cmds = []
    while t - t0 < seconds:
        v = tracker.step(pose, t)
        cmds.append(v)
        pose = _integrate(pose, v, dt)
        t += dt
        if on_tick:
            on_tick(t, pose)
        if until_arrived and tracker.status == TrackerStatus.ARRIVED and np.linalg.norm(v) < 1e-3:
            break
    _clock["t"] = t
    return pose, t - t0, np.array(cmds)


def test_reaches_target_and_respects_limits():
    cfg = TrackerConfig()
    tr = PointToPointTracker(cfg)
    tr.set_target(3.0, -1.0)
    pose, t, cmds = _run(tr, np.zeros(3), 15.0)
    assert tr.status == TrackerStatus.ARRIVED
    assert math.hypot(pose[0] - 3.0, pose[1] + 1.0) < 0.2
    assert t < 15.0
    assert np.all(cmds[:, 0] <= cfg.max_vx + 1e-6) and np.all(np.abs(cmds[:, 2]) <= cfg.max_wz + 1e-6)
    acc = np.diff(cmds, axis=0) / 0.002
    assert np.abs(acc[:, 0]).max() <= cfg.max_accel + 1e-3  # ruckig keeps the acceleration limit


def test_goal_yaw_is_reached_when_given():
    tr = PointToPointTracker(TrackerConfig())
    tr.set_target(1.0, 0.0, yaw=math.pi / 2)
    pose, _, _ = _run(tr, np.zeros(3), 15.0)
    assert abs(math.remainder(pose[2] - math.pi / 2, math.tau)) < 0.2


def test_preemption_turns_toward_the_new_target():
    tr = PointToPointTracker(TrackerConfig())
    tr.set_target(4.0, 0.0)
    pose, _, _ = _run(tr, np.zeros(3), 2.0, until_arrived=False)
    assert pose[0] > 0.3 and abs(pose[2]) < 0.2
    tr.set_target(pose[0], pose[1] + 3.0)  # now to the left
    pose2, _, _ = _run(tr, pose, 2.0, until_arrived=False)
    assert pose2[2] > pose[2] + 0.5  # turned counter-clockwise, toward +y
    assert pose2[1] > pose[1]


def test_safety_stop_blocks_forward_motion_but_not_turning():
    cfg = TrackerConfig()
    tr = PointToPointTracker(cfg)
    tr.set_target(3.0, 0.0)
    wall = np.array([[cfg.body_front + 0.2, y, 0.2] for y in np.linspace(-0.3, 0.3, 20)])
    tr.update_obstacles(wall)
    assert tr.obstacle_distance == pytest.approx(0.2)
    pose, _, cmds = _run(tr, np.zeros(3), 3.0, until_arrived=False)
    assert tr.status == TrackerStatus.BLOCKED and tr.safety_stops == 1
    assert np.all(cmds[:, 0] < 0.05) and abs(pose[0]) < 0.05
    tr.update_obstacles(None)
    pose, _, cmds = _run(tr, pose, 2.0, until_arrived=False)
    assert tr.status == TrackerStatus.ACTIVE and cmds[-1, 0] > 0.2


def test_cancel_stops_smoothly():
    tr = PointToPointTracker(TrackerConfig())
    tr.set_target(5.0, 0.0)
    pose, _, _ = _run(tr, np.zeros(3), 3.0, until_arrived=False)
    tr.cancel()
    _, _, cmds = _run(tr, pose, 2.0, until_arrived=False)
    assert tr.status == TrackerStatus.IDLE
    assert np.linalg.norm(cmds[-1]) < 1e-6 and np.abs(np.diff(cmds[:, 0])).max() < 0.01


def test_slippery_stretch_slows_the_tracker_down():
    cfg = TrackerConfig()
    tr = PointToPointTracker(cfg)
    tr.set_target(6.0, 0.0)
    pose, _, cmds = _run(tr, np.zeros(3), 3.0, until_arrived=False)
    assert cmds[-1, 0] > 0.9 * cfg.max_vx
    tr.set_slippery(True)  # the locomotion controller reports slipping feet
    pose, _, cmds = _run(tr, pose, 2.0, until_arrived=False)
    assert cmds[-1, 0] <= cfg.slip_speed_scale * cfg.max_vx + 1e-3 and tr.slippery_ticks > 0
    tr.set_slippery(False)
    _, _, cmds = _run(tr, pose, 2.0, until_arrived=False)
    assert cmds[-1, 0] > 0.9 * cfg.max_vx


def test_the_compiled_plan_gives_optis_iterates_across_resets():
    """The planner solves through one CasADi Function; the same problem through Opti's own calls (set_value,
    set_initial, solve; the inputs' guess kept over a reset, as Opti keeps it) gives the same commands."""
    from talk2escape.control.tracker import RecedingHorizonPlanner, wrap

    cfg = TrackerConfig()
    fast, ref = RecedingHorizonPlanner(cfg), RecedingHorizonPlanner(cfg)
    o, X, U = ref._opti, ref._X, ref._U
    rng = np.random.default_rng(1)
    pose, u, last = np.zeros(3), np.zeros(3), None
    for k in range(120):
        if k % 40 == 0:
            fast.reset()
            last = None
            goal = rng.uniform(-3, 3, 2)
        yaw_ref = float(rng.uniform(-3, 3))
        cmd = fast.solve(pose, goal, yaw_ref, 1.0, u)
        # the reference: Opti's calls on the same problem
        if last is not None:
            Xg = last[0].copy()
            Xg[:, 0] = pose
            o.set_initial(X, Xg)
            o.set_initial(U, last[1])
        else:
            o.set_initial(X, np.tile(pose.reshape(3, 1), (1, cfg.horizon + 1)))
        for name, value in (("x0", pose), ("goal", goal), ("yaw_ref", pose[2] + wrap(yaw_ref - pose[2])),
                            ("w_yaw", 1.0), ("u_prev", u)):
            o.set_value(ref._params[name], value)
        sol = o.solve()
        Xs, Us = np.array(sol.value(X)), np.array(sol.value(U)).reshape(3, -1)
        last = (np.hstack([Xs[:, 1:], Xs[:, -1:]]), np.hstack([Us[:, 1:], Us[:, -1:]]))
        np.testing.assert_allclose(cmd, Us[:, 0], atol=1e-9, err_msg=f"plan {k}")
        u = cmd
        pose = _integrate(pose, cmd, 0.1)


def _wall_points(pose, wall_x, cfg):
    """Body-frame points of a wall across the way at world x = wall_x (what the forward depth view sees)."""
    ys = np.linspace(-1.0, 1.0, 60)
    world = np.stack([np.full_like(ys, wall_x), pose[1] + ys], axis=1)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rel = world - pose[:2]
    body = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1], np.full(len(ys), 0.2)], axis=1)
    return body[body[:, 0] > 0]


def test_the_robot_brakes_before_a_wall_instead_of_walking_into_it():
    """A target beyond a wall 2.5 m ahead: the robot comes up to speed, then slows in time and stands at about
    the stop distance from the wall (before, it arrived at full speed and stood pressed against it)."""
    cfg = TrackerConfig()
    tr = PointToPointTracker(cfg)
    tr.set_target(5.0, 0.0)
    wall_x = 2.5 + cfg.body_front
    gaps = []

    def see(t, pose):
        tr.update_obstacles(_wall_points(pose, wall_x, cfg))
        gaps.append(wall_x - cfg.body_front - pose[0])

    pose, _, cmds = _run(tr, np.zeros(3), 8.0, until_arrived=False, on_tick=see)
    assert cmds[:, 0].max() > 0.5  # it did walk at speed
    assert tr.status == TrackerStatus.BLOCKED and abs(cmds[-1, 0]) < 1e-3
    assert min(gaps) > 0.25, min(gaps)  # the nose stays clear of the wall: braked before the stop distance
    assert min(gaps) < cfg.stop_distance + 0.1  # and went as near as the stop lets it


def test_held_by_the_safety_stop_the_robot_turns_to_face_its_target():
    """Held by a wall right ahead with the target 60 degrees to the left: the robot turns until it faces the
    target (the plan's own turn stalled some 25 degrees off), and only then counts as facing a shut way."""
    cfg = TrackerConfig()
    tr = PointToPointTracker(cfg)
    tr.set_target(3.0 * math.cos(math.radians(60)), 3.0 * math.sin(math.radians(60)))
    wall = np.array([[cfg.body_front + 0.1, y, 0.2] for y in np.linspace(-0.3, 0.3, 20)])  # moves with the body
    tr.update_obstacles(wall)
    pose, _, _ = _run(tr, np.zeros(3), 4.0, until_arrived=False)
    assert tr.status == TrackerStatus.BLOCKED
    assert abs(math.degrees(pose[2]) - 60.0) < cfg.blocked_facing_deg
    assert abs(pose[0]) < 0.05 and abs(pose[1]) < 0.05  # turned on the spot, no step into the wall
    assert not tr.turning_to_target


def test_a_walk_held_in_place_ends_as_stalled_and_a_slow_walk_does_not():
    cfg = TrackerConfig()
    held = PointToPointTracker(cfg)
    held.set_target(3.0, 0.0)
    pose, t, statuses = np.zeros(3), 0.0, []
    while held.status != TrackerStatus.STALLED and t < cfg.stall_s + 1.0:  # pushing: the pose never changes
        held.step(pose, t)
        statuses.append(held.status)
        t += 0.002
    assert held.status == TrackerStatus.STALLED and held.stalls == 1 and held.target is None
    first = statuses.index(TrackerStatus.STALLED) * 0.002
    assert cfg.stall_s < first < cfg.stall_s + 0.1
    backing = []  # then it backs straight off, the way it came in, and stands
    while held.backing_off:
        backing.append(held.step(pose, t))
        t += 0.002
    backing = np.array(backing)
    assert backing[:, 0].min() < -0.1 and np.abs(backing[:, 1:]).max() < 1e-9
    assert 0.5 * cfg.stall_backoff_m < -backing[:, 0].sum() * 0.002 < 1.5 * cfg.stall_backoff_m

    crawling = PointToPointTracker(cfg)  # slowed to a crawl (a slippery stretch, a rug) but getting there
    crawling.set_target(3.0, 0.0)
    pose, t = np.zeros(3), 0.0
    while t < 3 * cfg.stall_s:
        v = crawling.step(pose, t)
        pose = _integrate(pose, 0.1 * v, 0.002)
        t += 0.002
    assert crawling.status == TrackerStatus.ACTIVE and crawling.stalls == 0 and pose[0] > 0.3
