"""The reality stand-in's world keys: persons walking between the rooms, glass doors and mirrors (real MuJoCo)."""

import math

import mujoco
import numpy as np
import pytest

from talk2escape.config import RunConfig
from talk2escape.robot import go2
from talk2escape.robot.interface import LowCmd
from talk2escape.sim.reality import PEOPLE_DRAW, ROBOT_KEYS, Reality, RealityError, load_reality, random_reality
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.worlds import Pose2D
from talk2escape.sim.worlds.house import HouseWorld
from talk2escape.sim.worlds.people import LABEL, PERSON_RADIUS, SPEED_RANGE, plan_people, straight_walk
from talk2escape.sim.worlds.reality_world import WorldReality
from talk2escape.sim.worlds.reflective import GLASS_LABEL, MIRROR_LABEL, plan_reflective


def _cfg(world: str, seed: int = 0) -> RunConfig:
    cfg = RunConfig()
    return cfg.model_copy(update={"world": cfg.world.model_copy(update={"name": world, "seed": seed})})


def _free_around(occ, p, r=0.4) -> bool:
    return bool(occ.is_free(p)) and all(occ.is_free(p + r * np.array([math.cos(a), math.sin(a)]))
                                        for a in np.linspace(0, 2 * math.pi, 16, endpoint=False))


def _person_contacts_with_the_world(robot) -> list[str]:
    """Names of the non-robot geoms a person's capsule penetrates right now."""
    m, d = robot.model, robot.data
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    persons = set(robot.world_effects.people.geoms.tolist())
    out = []
    for k in range(d.ncon):
        g1, g2 = (int(g) for g in d.contact.geom[k])
        if (g1 in persons) != (g2 in persons):
            other = g2 if g1 in persons else g1
            if m.geom_group[other] != 1:  # 1: the robot's geoms
                out.append(m.geom(other).name)
    return out


def test_people_walk_seeded_tours_at_their_speed_and_never_enter_a_wall():
    world = HouseWorld(0)
    start = world.spawn
    robot = SimGo2(_cfg("house"), world=world, world_reality=WorldReality(people=3, seed=5))
    live = robot.scene.live
    assert live.simulated == ["people"] and len(live.paths) == 3 and not live.notes
    assert robot.model.nq == 20 + 2 * 3  # the robot's qpos first, then x, y per person
    # seeded: the same plan again, another seed another one
    again = plan_people(world.layout, 3, 5, (start.x, start.y))
    assert all(np.allclose(a.points, b.points) for a, b in zip(live.paths, again))
    assert not np.allclose(plan_people(world.layout, 1, 6, (start.x, start.y))[0].points[:2], live.paths[0].points[:2])
    rooms = set()
    for p in live.paths:
        assert SPEED_RANGE[0] <= p.speed <= SPEED_RANGE[1]
        assert np.linalg.norm(p.points[0] - [start.x, start.y]) >= 1.5
        ts = np.arange(0.0, p.period, 0.05)
        pos = np.array([p.at(t)[0] for t in ts])
        speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / 0.05
        walking = speed > 0.05
        assert walking.mean() > 0.5 and np.allclose(np.median(speed[walking]), p.speed, rtol=0.02)
        assert speed.max() <= p.speed * 1.001
        rooms |= {world.layout.room_at(*q).id for q in pos[::20] if world.layout.room_at(*q) is not None}
    assert len(rooms) >= 3  # they walk between rooms
    # never inside a wall or furniture: MuJoCo's own collision test over one whole round of every person
    qadr = robot.world_effects.people._qadr
    for t in np.arange(0.0, max(p.period for p in live.paths), 0.1):
        for i, p in enumerate(live.paths):
            robot.data.qpos[qadr[i]] = p.at(t)[0]
        assert not _person_contacts_with_the_world(robot), f"a person in a wall at t={t:.1f} s"
    # and the simulation moves them so: after 3 s of physics each is where its path says
    robot.reset()
    for _ in range(1500):
        robot.step()
    for i, p in enumerate(live.paths):
        assert np.allclose(robot.world_effects.people.positions(robot.data)[i], p.at(3.0)[0], atol=0.01)
    robot.close()


def test_a_person_in_view_is_in_the_rgb_depth_and_labels():
    # the empty world and an explicit person standing 2 m ahead of the robot (the camera looks forward)
    wr = WorldReality(paths=(straight_walk((2.0, 0.0), (2.0, 0.0)),))
    robot = SimGo2(_cfg("empty"), world_reality=wr)
    nominal = SimGo2(_cfg("empty"))
    for r in (robot, nominal):
        for _ in range(50):
            r.step()
    f, f0 = robot.grab_frame(), nominal.grab_frame()
    mask = f.segmentation == f.labels.index(LABEL)
    assert mask.sum() > 1000
    cam_x = f.pose_world[0, 3]
    assert np.median(f.depth[mask]) == pytest.approx(2.0 - PERSON_RADIUS - cam_x, abs=0.06)
    behind = f0.depth[mask]
    assert np.all((behind == 0) | (behind > 2.0 - cam_x))  # without them: the floor behind, or nothing
    assert np.abs(f.rgb[mask].astype(int) - f0.rgb[mask].astype(int)).mean() > 20
    d = robot.grab_depth()  # the odometry depth stream sees the person too
    h, w = d.depth.shape
    assert d.depth[h // 2 - 5: h // 2 + 5, w // 2 - 5: w // 2 + 5].mean() == pytest.approx(2.0 - PERSON_RADIUS - cam_x,
                                                                                           abs=0.1)
    robot.close()
    nominal.close()


def test_a_person_walking_into_the_standing_robot_pushes_it_by_contact():
    hold = LowCmd.hold(go2.STAND_Q.copy(), kp=40.0)

    def run(paths):
        robot = SimGo2(_cfg("empty"), world_reality=WorldReality(paths=paths) if paths else None)
        p0 = robot.ground_truth().pos.copy()
        prev, max_step, max_force = p0.copy(), 0.0, 0.0
        for _ in range(1250):  # 2.5 s
            robot.write_command(hold)
            robot.step()
            pos = robot.ground_truth().pos
            max_step, prev = max(max_step, float(np.linalg.norm(pos - prev))), pos.copy()
            if paths:
                max_force = max(max_force, float(robot.world_effects.people.contact_force(robot.model, robot.data)[0]))
        out = robot.ground_truth().pos - p0, max_step, max_force
        robot.close()
        return out

    still, _, _ = run(None)
    pushed, max_step, max_force = run((straight_walk((1.5, 0.05), (-3.0, 0.05), speed=1.2),))
    assert abs(still[0]) < 0.05
    assert pushed[0] < -0.5  # shoved back along the person's way
    assert max_force > 50.0  # through a contact ...
    assert max_step < 0.01  # ... that moves it, never a jump (m per 2 ms tick)


def _looking_at(world, centre, normal, distance):
    """A start pose ``distance`` in front of a surface, facing it; None where the floor is taken."""
    occ = world.occupancy()
    p = np.asarray(centre[:2]) + np.asarray(normal[:2]) * distance
    if not _free_around(occ, p):
        return None
    return Pose2D(float(p[0]), float(p[1]), math.atan2(-normal[1], -normal[0]))


def test_mirrors_give_the_reflected_depth_while_the_rgb_shows_them():
    world = HouseWorld(0)
    mirrors, _ = plan_reflective(world.layout, 3, None)
    wall = [m for m in mirrors if m.added]
    assert len(wall) == 2 and len(mirrors) > 2  # the house's own mirrors are in, too
    m, start = next((m, s) for m in wall if (s := _looking_at(world, m.centre, m.normal, 1.3)) is not None)
    frames = {}
    for refl in (False, True):
        robot = SimGo2(_cfg("house"), world=world, start=start,
                       world_reality=WorldReality(reflective=True, seed=3) if refl else None)
        for _ in range(50):
            robot.step()
        frames[refl] = robot.grab_frame(), robot.grab_depth()
        robot.close()
    f0, f = frames[False][0], frames[True][0]
    mask = f.segmentation == f.labels.index(MIRROR_LABEL)
    assert mask.sum() > 2000
    # in a nominal world the wall is there; with the mirror the depth reads the reflected room behind it, or nothing
    cam = f.pose_world[:3, 3]
    plane = float(np.dot(cam - np.array(m.centre), m.normal))
    assert np.median(f0.depth[mask]) == pytest.approx(plane, abs=0.25)
    d = f.depth[mask]
    assert np.all((d == 0) | (d > plane + 0.5))
    assert (d > plane + 0.5).mean() > 0.5 and (d == 0).any()
    assert np.abs(f.depth[~mask] - f0.depth[~mask]).max() < 1e-3  # nothing else changes
    # the RGB is rendered as ever, the mirror in it (silver), the depth stream is reflected too
    assert f.rgb.std() > 5 and f.rgb[mask].mean() > 150
    d0, d1 = frames[False][1].depth, frames[True][1].depth
    assert (np.abs(d1 - d0) > 0.5).sum() > 0.5 * mask.sum() * d1.size / f.depth.size


def test_a_glass_door_is_physical_and_the_depth_looks_through_it():
    world = HouseWorld(0)
    _, leaves = plan_reflective(world.layout, 3, (world.spawn.x, world.spawn.y))
    assert len(leaves) == 2
    found = None
    for leaf in leaves:
        x0, x1, y0, y1 = leaf.rect
        c = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 1.0])
        n = np.array([1.0, 0.0, 0.0]) if x1 - x0 < y1 - y0 else np.array([0.0, 1.0, 0.0])
        for s in (1.0, -1.0):
            start = _looking_at(world, c, s * n, 1.3)
            if start is not None:
                found = leaf, c, s * n, start
                break
        if found:
            break
    leaf, c, n, start = found
    frames = {}
    for refl in (False, True):
        robot = SimGo2(_cfg("house"), world=world, start=start,
                       world_reality=WorldReality(reflective=True, seed=3) if refl else None)
        for _ in range(50):
            robot.step()
        frames[refl] = robot.grab_frame()
        if refl:
            gid = robot.model.geom(f"{GLASS_LABEL}/{leaf.door_uid}").id
            assert robot.model.geom_contype[gid] and robot.model.geom_conaffinity[gid]  # it stops a robot
        robot.close()
    f0, f = frames[False], frames[True]
    h, w = f.depth.shape
    centre = (slice(h // 2 - 10, h // 2 + 10), slice(w // 2 - 10, w // 2 + 10))
    pane = float(np.dot(f.pose_world[:3, 3] - c, n))
    assert np.all(f.depth[centre] > pane + 0.3)  # through the pane, onto what is behind it
    assert np.array_equal(f.depth, f0.depth) or np.abs(f.depth - f0.depth).max() < 1e-3
    assert GLASS_LABEL not in {f.labels[i] for i in np.unique(f.segmentation)}
    assert np.abs(f.rgb[centre].astype(int) - f0.rgb[centre].astype(int)).mean() > 3  # tinted in the RGB


def test_world_keys_are_skipped_with_a_note_on_a_world_without_rooms():
    robot = SimGo2(_cfg("empty"), world_reality=WorldReality(people=2, reflective=True))
    live = robot.scene.live
    assert live.simulated == [] and robot.world_effects is None and robot.model.nq == 20
    assert any("people" in n and "'empty'" in n for n in live.notes)
    assert any("reflective" in n for n in live.notes)
    robot.close()


def test_world_keys_validate_and_draw(tmp_path):
    bad = tmp_path / "bad.yaml"
    for text, key in (("people: 5\n", "people"), ("people: -1\n", "people"), ("reflective: maybe\n", "reflective"),
                      ("world_seed: -3\n", "world_seed"), ("peeple: 2\n", "peeple")):
        bad.write_text(text)
        with pytest.raises(RealityError, match=key):
            load_reality(bad)
    good = tmp_path / "good.yaml"
    good.write_text("people: 2\nreflective: true\nworld_seed: 9\n")
    r = load_reality(good)
    assert r.unsimulated() == [] and r.world_reality() == WorldReality(people=2, reflective=True, seed=9)
    assert Reality(people=0, reflective=False).world_reality() is None and Reality().world_reality() is None
    seen = set()
    for seed in range(30):
        r = random_reality(seed)
        assert r.people in PEOPLE_DRAW and isinstance(r.reflective, bool) and r.world_seed == seed
        robot_only = random_reality(seed, world=False)
        assert robot_only.people is None and robot_only.reflective is None
        assert robot_only.robot_overrides() == r.robot_overrides() and set(r.robot_overrides()) == set(ROBOT_KEYS)
        seen.add((r.people, r.reflective))
    assert {p for p, _ in seen} == set(PEOPLE_DRAW) and {f for _, f in seen} == {True, False}


def test_the_bridge_serves_frames_with_the_persons_where_its_physics_has_them():
    """The payload frames come from the bridge's render process: it builds the same scene from the world keys and
    draws the persons at the physics' qpos."""
    from talk2escape.sim.bridge import SimBridge, SimPayload

    walk = straight_walk((2.0, 1.5), (2.0, 0.0), speed=1.2)
    bridge = SimBridge(_cfg("empty"), world_name="empty", payload=False, world_reality=WorldReality(paths=(walk,)))
    payload = SimPayload(bridge)
    try:
        for _ in range(1000):  # 2 s: the person has crossed into the middle of the view
            bridge.robot.step()
        frame = payload.grab_frame()
        assert frame.pose_world is None  # ground truth stays in the simulator
        mask = frame.segmentation == frame.labels.index(LABEL)
        h, w = mask.shape
        cols = np.flatnonzero(mask.any(axis=0))
        assert mask.sum() > 1000 and abs(cols.mean() - (w - 1) / 2) < 0.1 * w
        cam_x = bridge.robot.renderer.camera_pose_world(bridge.robot.data)[0, 3]
        assert np.median(frame.depth[mask]) == pytest.approx(2.0 - PERSON_RADIUS - cam_x, abs=0.06)
    finally:
        payload.close()
        bridge.close()
