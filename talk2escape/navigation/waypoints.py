"""From the MLLM's (view, u, v) to a waypoint the tracker can reach, using only what the robot sees.

1. The pixel is back-projected through that view's depth and its camera pose in the odometry frame.
   A pixel with no depth return (too far, a hole) or above the horizon is taken along its ray to
   the floor, or to ``max_range``.
2. The robot's own free-space map for this step is built from the four views' depth: points
   between ``obstacle_min_height`` and ``obstacle_max_height`` above the floor are obstacles, the
   rays up to them (and to floor returns) are free; obstacles are inflated by the robot radius.
3. The waypoint is moved to the reachable free cell nearest to the back-projected point and cut
   to ``max_step`` metres of path from the robot.

Nothing here knows the world: it runs on the real robot's frames the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from talk2escape.navigation.geodesic import OccupancyGrid, _grid_graph, string_pull
from talk2escape.perception.pointcloud import backproject, camera_to_body, remove_self, transform_points
from talk2escape.robot.interface import View


@dataclass(frozen=True)
class WaypointParams:
    max_range: float = 6.0  # m, cap for a pixel with no depth return
    max_step: float = 3.0  # m of path from the robot per reasoning step
    resolution: float = 0.05  # m per free-space cell
    window: float = 9.0  # m, side of the square free-space map around the robot
    robot_radius: float = 0.25  # m, obstacle inflation
    obstacle_min_height: float = 0.08  # m above the floor
    obstacle_max_height: float = 0.7  # m above the floor (the Go2 is ~0.4 m tall)
    stride: int = 4  # pixel stride when building the free-space map
    nominal_base_height: float = 0.27  # m, fallback floor estimate below the base
    blind_radius: float = 0.8  # m around the robot that the camera cannot see but is free
    path_weight: float = 0.2  # m of target gap one metre of extra path is worth
    # the Go2's footprint (0.70 x 0.31 m standing) plus how far a swinging foot reaches beyond it: an
    # in-place turn sweeps the circle of the footprint's half-diagonal plus the margin
    footprint_length: float = 0.70  # m
    footprint_width: float = 0.31  # m
    swing_margin: float = 0.05  # m
    turn_check: bool = True  # move to where the turn fits before turning in place toward the path
    turn_angle: float = 0.6  # rad of heading change to the path's first leg that counts as a turn in place
    turn_spot_search: float = 0.6  # m around the robot searched for a spot where the turn fits

    @property
    def turn_radius(self) -> float:
        """m from the base origin that an in-place turn sweeps (footprint half-diagonal + swing margin)."""
        return math.hypot(self.footprint_length / 2, self.footprint_width / 2) + self.swing_margin


@dataclass
class Waypoint:
    xy: np.ndarray  # (2,) odometry frame, where the tracker is sent
    raw: np.ndarray  # (3,) back-projected point before the reachability fix
    view: int
    u: float
    v: float
    depth_hit: bool  # the pixel had a depth return
    moved_m: float  # how far the reachability fix moved it
    path_m: float  # free-space path length from the robot
    path: np.ndarray | None = None  # (N, 2) odometry frame: robot -> corners -> xy, around obstacles
    turn_spot: np.ndarray | None = None  # (2,) where the robot moves first because its turn does not fit here


def pixel_of(view: View, u: float, v: float) -> tuple[int, int]:
    K = view.intrinsics
    # the grid drawn for the model (perception/prompt_views.py) puts u = 0 and u = 1 on the centres
    # of the first and last pixel columns
    col = int(np.clip(round(u * (K.width - 1)), 0, K.width - 1))
    row = int(np.clip(round(v * (K.height - 1)), 0, K.height - 1))
    return row, col


def floor_height(views: Sequence[View], params: WaypointParams = WaypointParams()) -> float:
    """Floor z in the odometry frame: the dominant low surface in the views (no labels needed)."""
    zs = []
    for v in views:
        pts = transform_points(v.pose_odom, backproject(v.depth, v.intrinsics, stride=8))
        base_z = v.base_pose_odom[2, 3]
        low = pts[(pts[:, 2] < base_z - 0.12) & (pts[:, 2] > base_z - 0.6)]
        if len(low):
            zs.append(low[:, 2])
    if not zs:
        return float(views[0].base_pose_odom[2, 3] - params.nominal_base_height)
    return float(np.median(np.concatenate(zs)))


def backproject_uv(view: View, u: float, v: float, floor_z: float,
                   params: WaypointParams = WaypointParams()) -> tuple[np.ndarray, bool]:
    """Odometry-frame 3D point seen at normalised pixel (u, v) of ``view``; and whether depth hit."""
    if not (0.0 <= u <= 1.0 and 0.0 <= v <= 1.0):
        raise ValueError(f"(u, v) = ({u}, {v}) outside [0, 1]")
    K = view.intrinsics
    row, col = pixel_of(view, u, v)
    # a small window tolerates a hole right at the chosen pixel
    r0, r1 = max(0, row - 2), min(K.height, row + 3)
    c0, c1 = max(0, col - 2), min(K.width, col + 3)
    patch = view.depth[r0:r1, c0:c1]
    hits = patch[patch > 0]
    T = view.pose_odom
    ray_cam = np.array([(col - K.cx) / K.fx, (row - K.cy) / K.fy, 1.0])
    if len(hits):
        d = float(view.depth[row, col]) if view.depth[row, col] > 0 else float(np.median(hits))
        return T[:3, :3] @ (ray_cam * d) + T[:3, 3], True
    ray = T[:3, :3] @ ray_cam
    origin = T[:3, 3]
    if ray[2] < -1e-6:  # looking down: meet the floor
        t = (floor_z - origin[2]) / ray[2]
        p = origin + t * ray
        horiz = p[:2] - origin[:2]
        dist = np.linalg.norm(horiz)
        if dist <= params.max_range:
            return p, False
    horiz = ray[:2] / (np.linalg.norm(ray[:2]) + 1e-9)
    return np.array([*(origin[:2] + params.max_range * horiz), floor_z]), False


class FreeSpace:
    """The robot's own 2D free-space map around it, from one four-view capture."""

    def __init__(self, views: Sequence[View], robot_xy: np.ndarray, params: WaypointParams = WaypointParams()):
        self.params = params
        p = params
        self.floor_z = floor_height(views, p)
        n = int(round(p.window / p.resolution))
        origin = (float(robot_xy[0] - p.window / 2), float(robot_xy[1] - p.window / 2))
        occ = np.zeros((n, n), bool)
        seen = np.zeros((n, n), bool)
        self.grid_origin = origin
        for view in views:
            body = remove_self(camera_to_body(backproject(view.depth, view.intrinsics, stride=p.stride),
                                              view.servo_angle))
            pts = transform_points(view.base_pose_odom, body)
            if not len(pts):
                continue
            h = pts[:, 2] - self.floor_z
            cam = view.pose_odom[:3, 3]
            obstacle = (h > p.obstacle_min_height) & (h < p.obstacle_max_height)
            # only a ray that reached the floor proves the floor under it free (a ray to the back of
            # a sofa passes over its seat)
            floor = h <= p.obstacle_min_height
            self._mark_rays(seen, origin, cam[:2], pts[floor, :2])
            rc = self._cells(pts[obstacle, :2], origin, n, p.resolution)
            occ[rc[:, 0], rc[:, 1]] = True
        self._finish(occ, seen, np.asarray(robot_xy, float), origin)

    @classmethod
    def from_occupancy(cls, obstacles: np.ndarray, origin: tuple[float, float], robot_xy,
                       params: WaypointParams = WaypointParams(), seen: np.ndarray | None = None,
                       floor_z: float = 0.0) -> "FreeSpace":
        """A map from an obstacle grid (rows = y, cols = x, ``params.resolution`` m cells) instead of views."""
        self = cls.__new__(cls)
        self.params = params
        self.floor_z = floor_z
        self.grid_origin = (float(origin[0]), float(origin[1]))
        occ = np.asarray(obstacles, bool)
        self._finish(occ, np.ones_like(occ) if seen is None else np.asarray(seen, bool),
                     np.asarray(robot_xy, float), self.grid_origin)
        return self

    def _finish(self, occ: np.ndarray, seen: np.ndarray, robot_xy: np.ndarray, origin) -> None:
        p = self.params
        n = occ.shape[0]
        # The camera cannot see the floor within ~0.8 m of the robot (it looks over the body): that
        # ring, where the robot has just walked or stands, counts as seen.
        rr, cc = self._cells(np.array([robot_xy]), origin, n, p.resolution)[0]
        yy, xx = np.ogrid[:n, :n]
        near = (yy - rr) ** 2 + (xx - cc) ** 2 <= (p.blind_radius / p.resolution) ** 2
        inflated = ndimage.binary_dilation(occ, structure=_disk(int(math.ceil(p.robot_radius / p.resolution))))
        self.obstacles = occ
        # paths may cross unseen gaps between views, never an (inflated) obstacle ...
        self.traversable = ~inflated
        self.traversable[max(0, rr - 1):rr + 2, max(0, cc - 1):cc + 2] = True  # never trapped in its own cell
        # ... but a waypoint is only placed where the robot has seen free floor
        self.free = self.traversable & (seen | near)
        self.grid = OccupancyGrid(~self.free, origin, p.resolution)
        # distance (m) from every cell to the nearest obstacle, for the footprint checks
        self.clearance = ndimage.distance_transform_edt(~occ) * p.resolution if occ.any() \
            else np.full(occ.shape, np.inf)

    # ---- footprint checks: does a turn or a pose fit -------------------------------------------
    def clearance_at(self, xy) -> float:
        """m from ``xy`` to the nearest obstacle seen (inf when none)."""
        n = self.obstacles.shape[0]
        r, c = _to_cells(np.array([xy], float), self.grid_origin, n, self.params.resolution)[0]
        return float(self.clearance[r, c])

    def can_turn_in_place(self, xy) -> bool:
        """The footprint and the swinging feet clear every obstacle through a full turn at ``xy``."""
        # half a cell of slack for the obstacle cell's own extent
        return self.clearance_at(xy) >= self.params.turn_radius + 0.5 * self.params.resolution

    def footprint_fits(self, xy, yaw: float) -> bool:
        """No obstacle inside the footprint (plus swing margin) placed at ``xy`` facing ``yaw``."""
        p = self.params
        hl, hw = p.footprint_length / 2 + p.swing_margin, p.footprint_width / 2 + p.swing_margin
        r = math.hypot(hl, hw) + p.resolution
        rows, cols = np.nonzero(self.obstacles)
        if not len(rows):
            return True
        ox = self.grid_origin[0] + (cols + 0.5) * p.resolution - xy[0]
        oy = self.grid_origin[1] + (rows + 0.5) * p.resolution - xy[1]
        near = ox * ox + oy * oy <= r * r
        c, s_ = math.cos(yaw), math.sin(yaw)
        bx, by = c * ox[near] + s_ * oy[near], -s_ * ox[near] + c * oy[near]
        return not bool(np.any((np.abs(bx) <= hl) & (np.abs(by) <= hw)))

    def turn_spot(self, robot_xy) -> np.ndarray | None:
        """The nearest traversable point within ``turn_spot_search`` where an in-place turn fits (None: none)."""
        p = self.params
        robot_xy = np.asarray(robot_xy, float)
        if self.can_turn_in_place(robot_xy):
            return robot_xy.copy()
        ok = self.traversable & (self.clearance >= p.turn_radius + 0.5 * p.resolution)
        rows, cols = np.nonzero(ok)
        if not len(rows):
            return None
        xy = np.column_stack([self.grid_origin[0] + (cols + 0.5) * p.resolution,
                              self.grid_origin[1] + (rows + 0.5) * p.resolution])
        d = np.linalg.norm(xy - robot_xy, axis=1)
        k = int(np.argmin(d))
        return xy[k] if d[k] <= p.turn_spot_search else None

    @staticmethod
    def _cells(xy: np.ndarray, origin: tuple[float, float], n: int, res: float) -> np.ndarray:
        return np.empty((0, 2), int) if len(xy) == 0 else _to_cells(xy, origin, n, res)

    def _mark_rays(self, seen: np.ndarray, origin, cam_xy: np.ndarray, ends: np.ndarray) -> None:
        """Cells between the camera and each return were seen through: free unless occupied."""
        if not len(ends):
            return
        n = seen.shape[0]
        res = self.params.resolution
        d = np.linalg.norm(ends - cam_xy, axis=1)
        steps = np.maximum(1, (d / res).astype(int))
        for frac in np.linspace(0.0, 1.0, int(steps.max()) + 1):
            pts = cam_xy + frac * (ends - cam_xy)
            rc = _to_cells(pts, origin, n, res)
            seen[rc[:, 0], rc[:, 1]] = True

    def reachable_waypoint(self, robot_xy: np.ndarray, target_xy: np.ndarray) -> tuple[np.ndarray, float]:
        """The reachable free point nearest to ``target_xy``, cut to ``max_step`` of path."""
        xy, length, _ = self.reachable_path(robot_xy, target_xy)
        return xy, length

    def reachable_path(self, robot_xy: np.ndarray, target_xy: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """Like :meth:`reachable_waypoint`, plus the free path to it shortened to its corners."""
        p = self.params
        n = self.free.shape[0]
        graph, index = _grid_graph(self.traversable, p.resolution)
        start = _to_cells(np.array([robot_xy]), self.grid_origin, n, p.resolution)[0]
        s_idx = index[start[0], start[1]]
        dist = dijkstra(graph, indices=int(s_idx), return_predecessors=True)
        d_all, pred = dist
        rows, cols = np.nonzero(self.free)
        ids = index[rows, cols]
        ok = np.isfinite(d_all[ids])
        rows, cols, ids = rows[ok], cols[ok], ids[ok]
        xy = np.column_stack([self.grid_origin[0] + (cols + 0.5) * p.resolution,
                              self.grid_origin[1] + (rows + 0.5) * p.resolution])
        gap = np.linalg.norm(xy - target_xy, axis=1)
        # nearest to the chosen point; among near-equals, the one on the robot's side of it
        best = int(np.argmin(gap + p.path_weight * d_all[ids]))
        # walk the path back from the best cell; keep the point max_step along it
        chain = [int(ids[best])]
        while chain[-1] != s_idx and pred[chain[-1]] >= 0:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        # graph node k is the k-th traversable cell in row-major order
        flat = np.flatnonzero(self.traversable)[np.array(chain)]
        r, c = np.divmod(flat, n)
        pts = np.column_stack([self.grid_origin[0] + (c + 0.5) * p.resolution,
                               self.grid_origin[1] + (r + 0.5) * p.resolution])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1) if len(pts) > 1 else np.zeros(0)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        k = int(np.searchsorted(cum, p.max_step)) if cum[-1] > p.max_step else len(pts) - 1
        pts = pts[:k + 1]
        pts[0] = robot_xy
        corners = string_pull(OccupancyGrid(~self.traversable, self.grid_origin, p.resolution), pts)
        return pts[-1], float(cum[k]), corners


def _to_cells(xy: np.ndarray, origin, n: int, res: float) -> np.ndarray:
    c = np.clip(((xy[:, 0] - origin[0]) / res).astype(int), 0, n - 1)
    r = np.clip(((xy[:, 1] - origin[1]) / res).astype(int), 0, n - 1)
    return np.column_stack([r, c])



def _disk(r: int) -> np.ndarray:
    y, x = np.ogrid[-r:r + 1, -r:r + 1]
    return x * x + y * y <= r * r


def waypoint_from_answer(views: Sequence[View], view_heading: int, u: float, v: float, robot_xy: np.ndarray,
                         params: WaypointParams = WaypointParams(), free: FreeSpace | None = None) -> Waypoint:
    """The whole chain: pixel -> 3D point -> reachable waypoint in the odometry frame."""
    by_heading = {vw.heading_deg: vw for vw in views}
    if view_heading not in by_heading:
        raise ValueError(f"view {view_heading} is not among the captured views {sorted(by_heading)}")
    free = free or FreeSpace(views, robot_xy, params)
    raw, hit = backproject_uv(by_heading[view_heading], u, v, free.floor_z, params)
    robot_xy = np.asarray(robot_xy, float)
    xy, path_m, path = free.reachable_path(robot_xy, raw[:2])
    spot = None
    if params.turn_check and path is not None and len(path) >= 2:
        T = views[0].base_pose_odom
        yaw = math.atan2(T[1, 0], T[0, 0])
        path, spot = turn_where_it_fits(free, path, yaw)
    return Waypoint(xy=xy, raw=raw, view=view_heading, u=u, v=v, depth_hit=hit,
                    moved_m=float(np.linalg.norm(xy - raw[:2])), path_m=path_m, path=path, turn_spot=spot)


def turn_where_it_fits(free: FreeSpace, path: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray | None]:
    """If the path's first leg needs an in-place turn that the footprint does not fit here, step first
    (without turning: the spot is close) to the nearest spot where it fits. Returns the path and the spot."""
    p = free.params
    lead = path[1] - path[0]
    far = float(np.linalg.norm(lead))
    if far < 1e-6:
        return path, None
    turn = abs(math.remainder(math.atan2(lead[1], lead[0]) - yaw, math.tau))
    if turn < p.turn_angle or free.can_turn_in_place(path[0]):
        return path, None
    spot = free.turn_spot(path[0])
    if spot is None or np.linalg.norm(spot - path[0]) < 0.5 * p.resolution:
        return path, None
    return np.vstack([path[:1], spot[None], path[1:]]), spot


class TopologicalGraph:
    """Visited places: a new node unless within ``delta`` of an existing one (then merged)."""

    def __init__(self, delta: float = 0.5):
        self.delta = delta
        self.nodes: list[np.ndarray] = []
        self.visits: dict[int, int] = {}
        self.edges: set[tuple[int, int]] = set()
        self.current: int | None = None

    def visit(self, xy: Sequence[float]) -> int:
        xy = np.asarray(xy, float)[:2]
        if self.nodes:
            d = np.linalg.norm(np.array(self.nodes) - xy, axis=1)
            k = int(np.argmin(d))
            if d[k] < self.delta:
                node = k
            else:
                node = len(self.nodes)
                self.nodes.append(xy)
        else:
            node = 0
            self.nodes.append(xy)
        self.visits[node] = self.visits.get(node, 0) + 1
        if self.current is not None and self.current != node:
            self.edges.add((min(self.current, node), max(self.current, node)))
        self.current = node
        return node

    def as_prompt_data(self) -> tuple[list[tuple[int, float, float]], list[tuple[int, int]]]:
        return [(i, float(p[0]), float(p[1])) for i, p in enumerate(self.nodes)], sorted(self.edges)
