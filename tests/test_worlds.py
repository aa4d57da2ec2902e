"""Procedural houses: determinism, doorways, occupancy and geodesics, rendering with labels."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from talk2escape.config import WorldConfig  # noqa: E402
from talk2escape.navigation.geodesic import (  # noqa: E402
    GeodesicMap,
    OccupancyGrid,
    inflate,
    line_of_sight,
    nearest_free,
    path_length,
)
from talk2escape.sim.semantics import LabelMap, label_of  # noqa: E402
from talk2escape.sim.worlds import HouseWorld, make_world, world_for_scene  # noqa: E402
from talk2escape.sim.worlds.house import generate_layout, house_spec  # noqa: E402
from talk2escape.sim.worlds.layout import MIN_DOOR_WIDTH  # noqa: E402
from talk2escape.sim.worlds.occupancy import geodesic_map, rasterize  # noqa: E402

SEEDS = (0, 2, 5)


def _empty_room(n: int = 80, res: float = 0.05) -> OccupancyGrid:
    occ = np.zeros((n, n), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(occ, (0.0, 0.0), res)


# ---- pure grid algorithms ---------------------------------------------------------------------

def test_world_cell_round_trip_and_inflation_radius():
    g = _empty_room()
    xy = np.array([[1.234, 2.345], [0.07, 3.9]])
    rc = g.world_to_cell(xy)
    assert np.all(np.abs(g.cell_to_world(rc) - xy) <= g.resolution / 2 + 1e-12)
    inf = inflate(g, 0.25)
    # border cells at x in [0, 0.05); a cell centre 0.275 m from the border is free, 0.225 m is not
    assert not inf.is_free([0.225, 2.0]) and inf.is_free([0.325, 2.0])
    assert nearest_free(inf, [0.1, 2.0])[0] == pytest.approx(0.325)


def test_geodesic_equals_euclidean_in_an_empty_room():
    gm = GeodesicMap(inflate(_empty_room(), 0.25))
    rng = np.random.default_rng(0)
    pts = rng.uniform(0.4, 3.6, size=(40, 2))
    for a, b in zip(pts[::2], pts[1::2]):
        assert gm.distance(a, b) == pytest.approx(float(np.linalg.norm(a - b)), abs=1e-9)
    # the 8-connected field itself: diagonal steps cost sqrt(2) res, straight steps res
    f = gm.field(gm.grid.cell_to_world([10, 10]))
    assert f[10, 30] == pytest.approx(20 * 0.05)
    assert f[30, 30] == pytest.approx(20 * math.sqrt(2) * 0.05)
    assert f[30, 40] == pytest.approx((20 * math.sqrt(2) + 10) * 0.05)


def test_geodesic_goes_around_a_wall():
    occ = _empty_room().occupied.copy()
    occ[:60, 40] = True  # a wall from the bottom, open at the top
    gm = GeodesicMap(inflate(OccupancyGrid(occ, (0, 0), 0.05), 0.25))
    a, b = np.array([1.0, 1.0]), np.array([3.0, 1.0])
    d = gm.distance(a, b)
    # around the wall tip at (2.0..2.05, 3.0) inflated by 0.25: at least the two straight legs to it
    tip = np.array([2.025, 3.0 + 0.25])
    assert d >= np.linalg.norm(tip - a) + np.linalg.norm(b - tip) - 0.1
    assert d < 1.15 * (np.linalg.norm(tip - a) + np.linalg.norm(b - tip))
    p = gm.path(a, b)
    assert np.allclose(p[0], a) and np.allclose(p[-1], b)
    assert all(line_of_sight(gm.grid, u, v) for u, v in zip(p[:-1], p[1:]))
    assert path_length(p) == pytest.approx(d)


def test_a_point_in_a_pocket_the_grid_cuts_off_is_measured_by_the_way_out():
    """A walking robot can end where the inflated grid does not reach (between furniture and a wall): its
    distance to the goal is the way out of the pocket plus the geodesic from there, never inf (one inf NE made
    a campaign's mean NE inf, house 1000 episode 3)."""
    occ = _empty_room().occupied.copy()
    occ[10:20, 10] = occ[10:20, 20] = occ[10, 10:21] = occ[20, 10:21] = True  # a closed 0.5 m box
    gm = GeodesicMap(inflate(OccupancyGrid(occ, (0, 0), 0.05), 0.1))
    inside, goal = np.array([0.775, 0.775]), np.array([3.0, 3.0])
    assert gm.distance(inside, goal) == math.inf  # the planning grid's answer
    d = gm.distance_from_anywhere(inside, goal)
    assert np.linalg.norm(goal - inside) < d < np.linalg.norm(goal - inside) + 1.0
    free_point = np.array([2.0, 3.0])
    assert gm.distance_from_anywhere(free_point, goal) == pytest.approx(gm.distance(free_point, goal))


# ---- houses -------------------------------------------------------------------------------------

def test_same_seed_same_world_byte_for_byte():
    xml_a = house_spec(3).to_xml()
    generate_layout.cache_clear()
    xml_b = house_spec(3).to_xml()
    assert xml_a == xml_b
    assert house_spec(4).to_xml() != xml_a
    m1, m2 = house_spec(3).compile(), house_spec(3).compile()
    for name in ("geom_pos", "geom_size", "geom_rgba", "geom_quat", "light_pos"):
        assert getattr(m1, name).tobytes() == getattr(m2, name).tobytes()


@pytest.mark.parametrize("seed", SEEDS)
def test_house_structure(seed):
    layout = generate_layout(seed)
    kinds = {r.kind for r in layout.rooms}
    assert {"living room", "hallway", "kitchen", "bedroom"} <= kinds
    assert len(layout.rooms) >= 6
    assert all(d.width >= MIN_DOOR_WIDTH for d in layout.doors)
    spec = house_spec(seed)
    model = spec.compile()
    assert 50 < model.ngeom < 400
    assert model.nlight <= 8 and not any(model.light_castshadow)
    labels = {label_of(model.geom(i).name) for i in range(model.ngeom)}
    assert {"wall", "floor", "door", "bed", "sofa", "fridge", "table", "plant"} <= labels
    assert "unknown" not in labels


@pytest.mark.parametrize("seed", SEEDS)
def test_every_room_and_door_is_reachable(seed):
    layout = generate_layout(seed)
    gm = geodesic_map(layout)
    spawn = layout.spawn[:2]
    assert gm.grid.is_free(spawn)
    for d in layout.doors:
        assert gm.grid.is_free(d.position), f"door {d.uid} blocked"
        assert gm.reachable(d.position, spawn)
    for r in layout.rooms:
        pts = gm.grid.cell_to_world(np.argwhere(gm.grid.free))
        inside = pts[(pts[:, 0] > r.x0) & (pts[:, 0] < r.x1) & (pts[:, 1] > r.y0) & (pts[:, 1] < r.y1)]
        assert len(inside) > 100, r.id
        assert gm.reachable(inside[len(inside) // 2], spawn), r.id


def test_geodesic_at_least_euclidean_in_a_house():
    gm = geodesic_map(generate_layout(0))
    free = gm.grid.cell_to_world(np.argwhere(gm.grid.free))
    rng = np.random.default_rng(1)
    idx = rng.choice(len(free), size=(12, 2))
    ratios = []
    for i, j in idx:
        a, b = free[i], free[j]
        d = gm.distance(a, b)
        e = float(np.linalg.norm(a - b))
        assert d >= e - 1e-9
        ratios.append(d / max(e, 1e-9))
    assert max(ratios) > 1.05  # walls do force detours somewhere


def test_occupancy_matches_the_spec_geometry():
    """The grid is rasterised from the same data as the MjSpec: wall geoms are occupied cells."""
    layout = generate_layout(0)
    grid = rasterize(layout)
    model = house_spec(0).compile()
    for gid in range(model.ngeom):
        name = model.geom(gid).name
        if label_of(name) in ("wall", "bed", "sofa", "fridge") and model.geom_pos[gid][2] < 1.6:
            assert not grid.is_free(model.geom_pos[gid][:2]), name


def test_aliased_rooms_look_alike():
    layout = generate_layout(0)
    assert layout.alias_pair is not None
    a, b = (layout.room(r) for r in layout.alias_pair)
    assert a.kind == b.kind == "bedroom"
    fa, fb = layout.furniture_in(a.id), layout.furniture_in(b.id)
    key = lambda f, r: (f.label, f.colour, round(f.x - r.x0, 3), round(f.y - r.y0, 3), f.yaw)  # noqa: E731
    assert [key(f, a) for f in fa] == [key(f, b) for f in fb]
    da = [d for d in layout.doors if a.id in d.rooms]
    db = [d for d in layout.doors if b.id in d.rooms]
    assert [(round(d.center - a.x0, 3), d.width, d.colour) for d in da] == \
           [(round(d.center - b.x0, 3), d.width, d.colour) for d in db]


def test_registry_and_scene_ids():
    w = make_world(WorldConfig(name="house", seed=7))
    assert isinstance(w, HouseWorld) and w.seed == 7
    assert world_for_scene("t2e/house_s0007").layout == w.layout
    from talk2escape.navigation.episodes import UnknownSceneError

    with pytest.raises(UnknownSceneError, match="mp3d/zsNo4HB9uLZ"):
        world_for_scene("mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb")


def test_house_renders_with_segmentation_labels():
    layout = generate_layout(0)
    sofa = next(f for f in layout.furniture if f.label == "sofa")
    fx, fy = sofa.forward
    spec = house_spec(0)
    d = np.array([-fx, -fy])  # look back at the sofa from 2.6 m in front of it
    spec.worldbody.add_camera(name="eye", pos=[sofa.x + 2.6 * fx, sofa.y + 2.6 * fy, 0.5],
                              xyaxes=[d[1], -d[0], 0, 0, 0, 1], fovy=60)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, 96, 128) as r:
        r.update_scene(data, camera="eye")
        rgb = r.render()
        r.enable_segmentation_rendering()
        r.update_scene(data, camera="eye")
        seg = r.render()
    assert rgb.std() > 5  # lit, not a blank frame
    labels = LabelMap.from_model(model)
    ids = labels.segment(seg)
    names = labels.names_in(ids, min_pixels=20)
    assert "sofa" in names and "floor" in names and "wall" in names
    # the sofa is where it should be: the centre column of the image
    col = np.nonzero((ids == labels.id("sofa")).any(axis=0))[0]
    assert col.min() < 64 < col.max()
