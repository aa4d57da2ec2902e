"""(view, u, v) -> 3D point -> reachable waypoint, against the known demo-room geometry."""

from __future__ import annotations

import numpy as np
import pytest

from talk2escape.config import RunConfig
from talk2escape.navigation.waypoints import TopologicalGraph, backproject_uv, waypoint_from_answer, FreeSpace
from talk2escape.robot.capture import capture_views
from talk2escape.sim.robot import SimGo2


@pytest.fixture(scope="module")
def demo_views():
    robot = SimGo2(RunConfig())  # demo room: sofa ahead (front face x = 2.0), plant left, table right
    for _ in range(200):
        robot.step()
    # the odometry frame here is the world frame (the estimate is exact at the start)
    views = capture_views(robot, robot.cfg.servo, lambda: robot.ground_truth().matrix())
    yield robot, views
    robot.close()


def test_back_projection_lands_on_the_world_point(demo_views):
    robot, views = demo_views
    front = views[0]
    # u, v of the sofa's front face centre, projected with the true camera pose
    p_world = np.array([2.0, 0.0, 0.25])
    T = np.linalg.inv(front.pose_world)
    pc = T[:3, :3] @ p_world + T[:3, 3]
    K = front.intrinsics
    # OpenCV pixel coordinates -> the grid's normalised coordinates (u = col / (W - 1))
    u = (K.fx * pc[0] / pc[2] + K.cx) / (K.width - 1)
    v = (K.fy * pc[1] / pc[2] + K.cy) / (K.height - 1)
    p, hit = backproject_uv(front, u, v, floor_z=0.0)
    assert hit and np.linalg.norm(p - p_world) < 0.05
    # a pixel in the left view lands in the +y half of the room
    p_left, _ = backproject_uv(views[1], 0.5, 0.8, floor_z=0.0)
    assert p_left[1] > 0.5 and abs(p_left[0]) < 0.6


def test_waypoint_is_moved_off_the_obstacle_toward_the_robot(demo_views):
    robot, views = demo_views
    free = FreeSpace(views, np.zeros(2))
    wp = waypoint_from_answer(views, 0, 0.5, 0.6, np.zeros(2), free=free)  # clicked on the sofa
    assert wp.depth_hit and wp.raw[0] == pytest.approx(2.0, abs=0.05)
    # in front of the sofa, outside its inflated footprint, still on the line to it
    assert 1.3 < wp.xy[0] < 1.8 and abs(wp.xy[1]) < 0.3
    assert free.floor_z == pytest.approx(0.0, abs=0.02)


def test_far_click_is_cut_to_max_step(demo_views):
    from talk2escape.navigation.waypoints import WaypointParams

    robot, views = demo_views
    params = WaypointParams(max_step=1.0)
    wp = waypoint_from_answer(views, 90, 0.5, 0.55, np.zeros(2), params)
    assert wp.path_m <= 1.0 + 0.1 and wp.xy[1] > 0.6


def test_topological_graph_merges_within_delta():
    g = TopologicalGraph(delta=0.5)
    assert g.visit([0, 0]) == 0
    assert g.visit([0.3, 0.2]) == 0  # 0.36 m away: merged
    assert g.visit([1.0, 0.0]) == 1
    assert g.visit([0.1, 0.1]) == 0
    assert g.visits == {0: 3, 1: 1} and g.edges == {(0, 1)}


def test_waypoint_path_goes_around_obstacles(demo_views):
    from talk2escape.navigation.geodesic import OccupancyGrid, line_of_sight
    from talk2escape.navigation.waypoints import WaypointParams

    robot, views = demo_views
    params = WaypointParams(max_step=6.0)
    free = FreeSpace(views, np.zeros(2), params)
    # the wall behind the sofa: the reachable point is beside the sofa, the path bends around it
    wp = waypoint_from_answer(views, 0, 0.5, 0.3, np.zeros(2), params, free)
    assert wp.path is not None and np.allclose(wp.path[0], 0.0) and np.allclose(wp.path[-1], wp.xy)
    blocked = OccupancyGrid(~free.traversable, free.grid_origin, params.resolution)
    for a, b in zip(wp.path[:-1], wp.path[1:]):
        assert line_of_sight(blocked, a, b)  # every leg of the path is clear of (inflated) obstacles
    assert not line_of_sight(blocked, wp.path[0], [2.4, 0.0])  # while the sofa itself is not


def _wall_map(wall_y: float, params):
    """A 4 m x 4 m map around the origin with a wall along x at y = wall_y."""
    n = int(round(4.0 / params.resolution))
    origin = (-2.0, -2.0)
    occ = np.zeros((n, n), bool)
    row = int((wall_y - origin[1]) / params.resolution)
    occ[row, :] = True
    return FreeSpace.from_occupancy(occ, origin, np.zeros(2), params)


def test_footprint_check_refuses_an_in_place_turn_next_to_a_wall_that_the_radius_check_allows():
    from talk2escape.navigation.waypoints import WaypointParams, turn_where_it_fits

    params = WaypointParams()
    free = _wall_map(0.34, params)  # the fall: turning 0.34 m from a wall
    # the current check: the robot's cell is outside the wall inflated by robot_radius, so it may stand
    # and turn there
    centre = int(2.0 / params.resolution)  # the robot's cell (the map's origin is at (-2, -2))
    assert free.traversable[centre, centre] and free.free[centre, centre]
    assert 0.3 < free.clearance_at((0.0, 0.0)) < 0.36
    # the footprint check: a Go2 (0.70 x 0.31 m + swing margin) sweeps 0.43 m when it turns
    assert params.turn_radius == pytest.approx(0.433, abs=0.01)
    assert not free.can_turn_in_place((0.0, 0.0))
    assert free.footprint_fits((0.0, 0.0), 0.0)  # standing parallel to the wall fits ...
    assert not free.footprint_fits((0.0, 0.0), np.pi / 2)  # ... facing the wall does not
    # a path that starts with a turn toward the wall's end first steps away from the wall
    path = np.array([[0.0, 0.0], [0.0, -1.5]])  # the robot faces +x, the path leaves toward -y
    new, spot = turn_where_it_fits(free, path, yaw=0.0)
    assert spot is not None and len(new) == 3 and np.allclose(new[1], spot)
    assert free.can_turn_in_place(spot) and spot[1] < -0.05 and np.linalg.norm(spot) <= params.turn_spot_search
    # far enough from the wall, the same turn is allowed where it is
    far = _wall_map(0.6, params)
    assert far.can_turn_in_place((0.0, 0.0))
    assert turn_where_it_fits(far, path, yaw=0.0)[1] is None
