"""(view, u, v) -> 3D point -> reachable waypoint, against the known demo-room geometry."""

from __future__ import annotations

import numpy as np
import pytest

from talk2escape.config import RunConfig
from talk2escape.navigation.waypoints import TopologicalGraph, backproject_uv, waypoint_from_answer, FreeSpace
from talk2escape.robot.capture import capture_views
from talk2escape.robot.sim import SimGo2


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
