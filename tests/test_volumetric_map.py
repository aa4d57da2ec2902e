"""The volumetric map and the topological graph against a real simulated house and real rendered views.

House seed 0 (``talk2escape.sim.worlds.house``): the living room spans x 0..5.15 (the robot spawns in it
at (2.575, 4.875) facing +x), the hallway runs east from it (x 5.15..13.75, y 3.9..5.65) through a
1.55 m doorway at x = 5.15, and two bedrooms sit south of the hallway side by side (x 5.15..9.45 and
9.45..13.75, y 0..3.9), split by a wall at x = 9.45, each with its own door onto the hallway. The views
are posed with the ground truth (odometry frame = world frame); the ground truth is read here, in the
test, never by the map.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from talk2escape.bench.map_fusion import place_robot
from talk2escape.config import RunConfig, WorldConfig
from talk2escape.navigation.geodesic import GeodesicMap, OccupancyGrid, path_length
from talk2escape.navigation.topo_graph import CANDIDATE, VISITED, TopoGraphConfig, TopologicalGraph
from talk2escape.perception.volumetric_map import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    VolumetricMap,
    VolumetricMapConfig,
)
from talk2escape.robot.capture import capture_views
from talk2escape.sim.robot import SimGo2
from talk2escape.sim.worlds.house import HouseWorld
from talk2escape.sim.worlds.occupancy import rasterize

SPOTS = {  # name: (x, y, yaw) in the world
    "spawn": (2.575, 4.875, 0.0),
    "bedroom_1": (7.6, 2.6, math.pi / 2),  # facing its door
    "bedroom_2": (11.8, 2.6, math.pi / 2),
    "hallway": (8.6, 4.8, 0.0),  # between the two bedroom doors
}
# free floor on either side of the wall between the bedrooms (x = 9.45), 1.2 m apart
BEDROOM_1_BY_WALL = (8.9, 2.9)
BEDROOM_2_BY_WALL = (10.1, 2.7)


@pytest.fixture(scope="module")
def captures():
    cfg = RunConfig(world=WorldConfig(name="house", seed=0))
    robot = SimGo2(cfg)
    out = {}
    try:
        for name, (x, y, yaw) in SPOTS.items():
            place_robot(robot, x, y, yaw)
            out[name] = capture_views(robot, cfg.servo, lambda: robot.ground_truth().matrix())
    finally:
        robot.close()
    return out


@pytest.fixture(scope="module")
def house():
    return HouseWorld(0)


@pytest.fixture(scope="module")
def spawn_map(captures):
    m = VolumetricMap()
    m.integrate(captures["spawn"])
    return m


def _cells_of(m: VolumetricMap, code: int) -> np.ndarray:
    return m.cell_to_xy(np.argwhere(m.occupancy_grid() == code))


def _truth_at(grid: OccupancyGrid, xy: np.ndarray, tolerance_cells: int = 0) -> np.ndarray:
    """Ground-truth occupancy at points, with a tolerance (any occupied cell within it)."""
    from scipy import ndimage

    occ = grid.occupied
    if tolerance_cells:
        occ = ndimage.binary_dilation(occ, iterations=tolerance_cells)
    rc = np.clip(grid.world_to_cell(xy), 0, np.array(grid.shape) - 1)
    return occ[rc[:, 0], rc[:, 1]]


# ---- the map against the house ------------------------------------------------------------------------

def test_occupied_cells_lie_on_the_house(spawn_map, house):
    occupied = _cells_of(spawn_map, OCCUPIED)
    assert len(occupied) > 300  # the living room's walls and furniture legs: hundreds of cells
    truth = house.occupancy()  # walls, door jambs, furniture footprints, outside
    on_truth = _truth_at(truth, occupied, tolerance_cells=2)  # 0.1 m: the TSDF's band behind a face
    assert on_truth.mean() > 0.98, f"only {on_truth.mean():.1%} of the occupied cells lie on the house"


def test_the_walls_the_robot_faces_are_occupied(spawn_map, house):
    """Every stretch of wall next to floor the map has seen free is occupied in the map (10 cm slack)."""
    from scipy import ndimage

    walls = rasterize(house.layout, furniture=[], include_outside=False)
    free_truth = ~house.occupancy().occupied
    face = walls.occupied & ndimage.binary_dilation(free_truth)
    face_xy = walls.cell_to_world(np.argwhere(face))
    # the wall faces bordering floor that the map calls free: those the robot saw
    near = face_xy[:, None, :] + np.array([[0.1, 0], [-0.1, 0], [0, 0.1], [0, -0.1]])[None]
    seen = np.any(spawn_map.is_free(near.reshape(-1, 2)).reshape(len(face_xy), 4), axis=1)
    seen_faces = face_xy[seen]
    assert len(seen_faces) > 400
    occ = spawn_map.occupancy_grid() == OCCUPIED
    occ_near = ndimage.binary_dilation(occ, iterations=2)
    rc = spawn_map.xy_to_cell(seen_faces)
    hit = occ_near[rc[:, 0], rc[:, 1]]
    assert hit.mean() > 0.95, f"only {hit.mean():.1%} of the seen wall faces are occupied in the map"


def test_free_space_is_free_floor(spawn_map, house):
    truth = house.occupancy()
    free = _cells_of(spawn_map, FREE)
    assert len(free) * spawn_map.cell_size ** 2 > 25.0  # m^2: most of the 50 m^2 living room and some hallway
    walls = rasterize(house.layout, furniture=[])  # furniture footprints are not solid (the floor under a table is free)
    on_wall = _truth_at(walls, free)
    assert on_wall.mean() < 0.005, f"{on_wall.mean():.2%} of the free cells are inside a wall"
    # around the robot (the disc its camera cannot see included) the floor is free
    robot = np.array(SPOTS["spawn"][:2])
    ring = np.stack(np.meshgrid(np.linspace(-0.7, 0.7, 15), np.linspace(-0.7, 0.7, 15)), -1).reshape(-1, 2)
    ring = robot + ring[np.linalg.norm(ring, axis=1) <= 0.7]
    floor = ~_truth_at(truth, ring)
    assert spawn_map.is_free(ring[floor]).mean() > 0.98
    assert spawn_map.is_free(robot) and spawn_map.reachable(robot, robot + [0.5, 0.0])


def test_frontiers_open_onto_the_rooms_beyond_the_doorways(spawn_map, house):
    frontiers = spawn_map.frontiers()
    assert frontiers, "no frontier from the middle of the living room"
    assert all(f.cells >= spawn_map.cfg.frontier_min_cells for f in frontiers)
    robot = SPOTS["spawn"][:2]
    beyond = [f for f in frontiers if f.anchor_xy[0] > 5.3]  # past the living room's east wall
    assert beyond, f"no frontier beyond the doorways: {[tuple(np.round(f.xy, 2)) for f in frontiers]}"
    assert any(spawn_map.reachable(robot, f.anchor_xy) for f in beyond)
    # the doorways the robot sees open from here (into bedroom 1 and the kitchen, off the hallway; into
    # the kitchen from the living room) each have a frontier right at them
    doors = {d.uid: d for d in house.layout.doors}
    for uid in (1, 3, 4):
        d = doors[uid]
        centre = np.array([d.center, d.line] if d.axis == "x" else [d.line, d.center])
        gap = min(np.linalg.norm(f.anchor_xy - centre) for f in frontiers)
        assert gap < 0.8, f"no frontier at door {uid} ({centre}): nearest {gap:.2f} m"
    for f in frontiers:  # a frontier cell is free floor that borders unknown space
        assert spawn_map.is_free(f.anchor_xy)
        assert not _truth_at(rasterize(house.layout, furniture=[]), f.anchor_xy[None])[0]
        r, c = spawn_map.xy_to_cell(f.anchor_xy)
        grid = np.pad(spawn_map.occupancy_grid(), 1, constant_values=UNKNOWN)
        assert (grid[r:r + 3, c + 1] == UNKNOWN).any() or (grid[r + 1, c:c + 3] == UNKNOWN).any()


def test_reachable_is_false_through_a_wall_until_a_way_round_is_seen(captures):
    m = VolumetricMap()
    m.integrate(captures["bedroom_1"])
    m.integrate(captures["bedroom_2"])
    a, b = np.array(BEDROOM_1_BY_WALL), np.array(BEDROOM_2_BY_WALL)
    assert m.is_free(a) and m.is_free(b)  # both sides seen ...
    segment = a + np.linspace(0, 1, 50)[:, None] * (b - a)
    assert (m.state_at(segment) == OCCUPIED).any()  # ... and the wall between them
    assert m.reachable(a, SPOTS["bedroom_1"][:2]) and m.reachable(b, SPOTS["bedroom_2"][:2])
    assert not m.reachable(a, b)
    assert m.check_waypoint(a, b).reason == "unreachable"
    # the hallway between the two doors seen: now a way round, through both doors, not through the wall
    m.integrate(captures["hallway"])
    assert m.reachable(a, b)
    geo = GeodesicMap(OccupancyGrid(~m.traversable(), m.origin, m.cell_size))
    length = path_length(geo.path(a, b))
    assert length > 2.5 * np.linalg.norm(b - a), f"a {length:.2f} m path for a 1.2 m gap: it went through the wall"


def test_check_waypoint_rejects_walls_and_unseen_rooms(spawn_map):
    robot = SPOTS["spawn"][:2]
    assert spawn_map.check_waypoint(robot, (3.5, 4.0)).ok
    assert spawn_map.check_waypoint(robot, (5.15, 2.4)) == type(spawn_map.check_waypoint(robot, robot))(False, "occupied")
    behind_wall = spawn_map.check_waypoint(robot, (7.0, 2.0))  # bedroom 1, behind the living room's east wall
    assert not behind_wall.ok and behind_wall.reason == "unknown"


def test_top_down_image_maps_points_to_pixels(spawn_map):
    img = spawn_map.top_down_image(pixels_per_m=40)
    assert img.rgb.dtype == np.uint8 and img.rgb.ndim == 3 and img.rgb.shape[2] == 3
    col, row = np.round(img.pixel_of(SPOTS["spawn"][:2])).astype(int)
    assert 0 <= row < img.rgb.shape[0] and 0 <= col < img.rgb.shape[1]
    # north up: a point 1 m further +y is 40 px higher in the image
    col2, row2 = img.pixel_of(np.array(SPOTS["spawn"][:2]) + [0.0, 1.0])
    assert row2 == pytest.approx(row - 40, abs=1) and col2 == pytest.approx(col, abs=1)
    # a wall pixel is dark, the floor next to the robot light
    wc, wr = np.round(img.pixel_of((5.15, 2.4))).astype(int)
    assert img.rgb[wr - 1:wr + 2, wc - 1:wc + 2].min() < 80
    assert img.rgb[row + 12, col].min() > 200


def test_the_volume_grows_and_keeps_what_it_had(captures):
    small = VolumetricMapConfig(initial_extent=4.0, grow_step=2.0)
    m = VolumetricMap(small)
    m.integrate(captures["spawn"])
    reference = VolumetricMap()
    reference.integrate(captures["spawn"])
    pts = reference.cell_to_xy(np.argwhere(reference.occupancy_grid() != UNKNOWN))
    assert np.array_equal(m.state_at(pts), reference.state_at(pts))
    with pytest.raises(ValueError):
        VolumetricMapConfig(voxel_size=0.05, cell_size=0.07)


def test_a_dropped_frame_is_skipped(captures):
    from dataclasses import replace

    views = list(captures["spawn"])
    front = views[0]
    # the driver lost the front frame: all-zero depth, flagged dropped (garbage depth would show if used)
    views[0] = replace(front, frame=replace(front.frame, depth=np.full_like(front.depth, 0.3), dropped=True))
    m = VolumetricMap()
    m.integrate(views)
    ahead = m.state_at((4.5, 4.9))  # 2 m ahead: only the front view sees it
    assert ahead == UNKNOWN and m.is_free(SPOTS["spawn"][:2])
    assert m.state_at((2.5, 6.5)) == FREE  # the left view still counts


def test_coarser_floor_cells_pool_the_columns(captures):
    m = VolumetricMap(VolumetricMapConfig(cell_size=0.1))
    m.integrate(captures["spawn"])
    assert m.cell_size == 0.1
    assert m.state_at((5.15, 2.4)) == OCCUPIED and m.is_free(SPOTS["spawn"][:2])
    assert m.frontiers()


# ---- the topological graph ----------------------------------------------------------------------------

def test_visits_merge_within_the_radius_and_a_return_is_a_loop():
    g = TopologicalGraph(TopoGraphConfig(merge_radius=0.8))
    a = g.add_visit((0.0, 0.0))
    assert g.add_visit((0.5, 0.3)) == a and g.nodes[a].visits == 2
    assert not g.loop_detected  # standing still (or nearly) is no loop
    b = g.add_visit((1.0, 0.0))  # 1.0 m from a: a new place
    assert b != a
    c = g.add_visit((2.0, 0.0))
    assert not g.loop_detected
    back = g.add_visit((0.2, -0.1))  # back where it started
    assert back == a and g.loop_detected and g.loops == [(g.step, a)]
    assert g.nodes[a].visits == 3
    assert {(a, b), (b, c), (a, c)} == g.edges
    data = g.as_prompt_data(heading_rad=math.pi)
    assert data["loop"] and data["current"] == a and data["revisited"] == [a]
    nodes = {n["id"]: n for n in data["nodes"]}
    # distances and bearings are from where the robot stands now, (0.2, -0.1)
    assert nodes[c]["kind"] == VISITED and nodes[c]["distance_m"] == pytest.approx(math.hypot(1.8, 0.1), abs=0.01)
    assert nodes[c]["bearing_deg"] == pytest.approx(math.degrees(math.atan2(0.1, 1.8)), abs=0.1)  # ~ +x
    assert nodes[c]["relative_bearing_deg"] == pytest.approx(-176.8, abs=0.1)  # behind a robot facing -x, to its right
    assert g.add_visit((2.0, 0.5)) == c and g.loop_detected


def test_candidates_sit_at_reachable_frontiers_and_become_places(spawn_map):
    g = TopologicalGraph()
    robot = np.array(SPOTS["spawn"][:2])
    start = g.add_visit(robot)
    ids = g.update_candidates(spawn_map.frontiers(), spawn_map)
    assert ids and set(ids) == {n.id for n in g.candidates()}
    cands = g.candidates()
    for c in cands:
        assert spawn_map.reachable(robot, c.xy)
        assert np.linalg.norm(c.xy - robot) >= g.cfg.merge_radius
        assert (min(c.id, start), max(c.id, start)) in g.edges
    for i, c in enumerate(cands):  # merged within the radius
        for d in cands[i + 1:]:
            assert np.linalg.norm(c.xy - d.xy) >= g.cfg.merge_radius
    # an unreachable frontier (behind the east wall, unseen) makes no candidate
    assert g.update_candidates(np.array([[7.0, 2.0]]), spawn_map, sizes=[50]) == []
    ids = g.update_candidates(spawn_map.frontiers(), spawn_map)
    # the same frontiers again: the same candidates, same ids
    assert set(ids) <= {n.id for n in g.nodes.values()}
    target = g.nodes[ids[0]]
    data = g.as_prompt_data(map=spawn_map)
    item = next(n for n in data["nodes"] if n["id"] == target.id)
    assert item["kind"] == CANDIDATE and item["path_m"] >= item["distance_m"] - 0.3
    # walking to a candidate makes it a visited place with the same id
    assert g.add_visit(target.xy + [0.1, 0.0]) == target.id
    assert g.nodes[target.id].kind == VISITED and g.nodes[target.id].visits == 1
    assert (min(start, target.id), max(start, target.id)) in g.edges
    # the drawing puts something on the image at every node
    img = spawn_map.top_down_image()
    before = img.rgb.copy()
    g.draw(img, spawn_map)
    for n in g.nodes.values():
        col, row = np.round(img.pixel_of(n.xy)).astype(int)
        assert np.any(before[row - 3:row + 4, col - 3:col + 4] != img.rgb[row - 3:row + 4, col - 3:col + 4])
