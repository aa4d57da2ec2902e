"""A TSDF volume fused from the four views of every reasoning step, and its floor-plane products.

The robot's own map of where it has been and what it has seen: each step's four depth views are
fused, with their *estimated* camera poses (``View.pose_odom``), into a truncated signed distance
volume over a height band above the floor. From the volume come, on the floor plane:

* an occupancy grid (unknown / free / occupied, :meth:`VolumetricMap.occupancy_grid`),
* frontiers: clusters of free cells next to unknown ones (:meth:`VolumetricMap.frontiers`),
* free-space and reachability checks for a waypoint (:meth:`VolumetricMap.is_free`,
  :meth:`VolumetricMap.reachable`, :meth:`VolumetricMap.check_waypoint`), over free cells with the
  obstacles inflated by the robot radius,
* a top-down RGB image to draw a graph on (:meth:`VolumetricMap.top_down_image`).

Nothing here knows the world: it runs on the real robot's frames the same way.

How a floor cell is classified
------------------------------
The volume is dense (rows = y, columns = x, layers = z, one ``voxel_size`` apart, from the floor to
the band's top), grows when a view's returns reach past it, and is updated projectively: every voxel in a view's frustum is projected into the
depth image and gets the truncated distance ``(depth - z) / truncation`` (clipped to 1) averaged into
it, unless it lies more than ``truncation`` behind the surface (then it is occluded and left alone).
Depth beyond ``max_depth`` counts only as free space up to ``max_depth`` (stereo noise grows with
z^2; the ray still proves the space in front empty). A floor cell (one voxel column) is

* *occupied* when a voxel between ``obstacle_min_height`` and ``obstacle_max_height`` above the
  floor lies just behind a surface (TSDF < 0): a wall, a chair leg, a sofa front;
* *free* when it is not occupied and the layers right above the floor were seen empty (TSDF > 0):
  only a view of the floor itself proves a cell free (a ray to the back of a sofa passes over its
  seat, not through it); the disc around each pose that the camera cannot see (it looks over the
  robot's body) counts as free too, up to the first obstacle;
* *unknown* otherwise.

Two clean-ups follow on the floor grid: unknown channels narrower than ``2 gap_close_radius`` between
seen cells (the wedges between two neighbouring views of the sweep, the shadow of a chair leg) are
closed, continuing an obstacle they touch and free elsewhere; and small unknown pockets bordered
mostly by free cells (the floor the robot's own head hides) are filled. Neither is a way into unseen
space, and left alone each would be a frontier.

Pixels on the robot's own body (:data:`~talk2escape.perception.pointcloud.SELF_BOX_MIN`) are
dropped before fusion, as the depth odometry drops them.

Choice of backend, by measurement
---------------------------------
Wall milliseconds to fuse one four-view step, mean / p95 over 8 steps x 3 passes
(``python -m talk2escape.bench.map_fusion``: simulated house seed 0, ``voxel_size`` 0.05 m,
truncation 0.15 m, max depth 5 m, band 0..0.7 m above the floor), on this 2-core machine with other
work beside it (load average ~2.5):

=====================================  ====================  ====================
backend                                320x240 depth         640x480 depth
=====================================  ====================  ====================
numba, this module (serial)            8.7 / 21.6 fusion     12.0 / 16.0 fusion
  + floor grid, frontiers, inflation   7.5 / 11.6            6.7 / 7.9
numba, this module (``parallel``)      8.3 / 22.6 fusion     --
Open3D 0.20 ``VoxelBlockGrid`` (CPU)   12.6 / 19.1 fusion    37.0 / 50.8 fusion
  + reading its voxels back to numpy   13.6 / 30.5           16.4 / 34.2
Open3D 0.20 ``ScalableTSDFVolume``     8.7 / 11.4 fusion     34.2 / 53.1 fusion
vdbfusion 0.1.6                        not installable       not installable
=====================================  ====================  ====================

The p95 of this module is its first step (allocating the volume) and the one that grows it. Open3D's
voxel-block grid fuses 1.4x slower at 320x240 and 3x slower at 640x480, and its sparse blocks
must then be copied out (another 14-16 ms) before a floor grid can be built from them; its legacy
``ScalableTSDFVolume`` gave an almost empty surface (~400 points where ``UniformTSDFVolume`` finds
thousands on the same RGBD images) and exposes no TSDF values at all; vdbfusion's wheels stop at
CPython 3.10, with no source distribution, so it does not install on this project's Python 3.11.
Fusion plus floor products here take 16 ms (320x240) and 19 ms (640x480) a step on average; Open3D's
fusion plus the read-back alone take 26 and 53 ms, before any floor grid is built. Hence the numba
kernels; they add no dependency (numba already compiles the control kernels). The serial kernel is
the default: the parallel one gained little under load, where an OpenMP team waits for its slowest
thread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
from numba import njit, prange
from scipy import ndimage

from talk2escape.perception.pointcloud import SELF_BOX_MAX, SELF_BOX_MIN
from talk2escape.robot.interface import View

UNKNOWN, FREE, OCCUPIED = 0, 1, 2  # the occupancy grid's cell codes

_RGB_UNKNOWN = (150, 150, 150)
_RGB_FREE = (250, 250, 250)
_RGB_OCCUPIED = (40, 40, 40)
_RGB_FRONTIER = (40, 170, 240)
_RGB_TRAJECTORY = (230, 120, 30)


@dataclass(frozen=True)
class VolumetricMapConfig:
    """Everything :class:`VolumetricMap` is built from (odometry frame: z up, floor at ``floor_z``)."""

    voxel_size: float = 0.05  # m
    truncation: float = 0.15  # m; the TSDF's band behind a surface (3 voxels: depth noise and wall thickness)
    min_depth: float = 0.25  # m along the optical axis; nearer returns are dropped
    max_depth: float = 5.0  # m; farther returns only prove the space up to here free
    max_weight: float = 32.0  # running-average weight cap, so that a moved chair or an opened door re-carves
    floor_z: float = 0.0  # m, the floor's height in the odometry frame
    obstacle_min_height: float = 0.08  # m above the floor; lower things (sills, rugs, cables) are stepped over
    obstacle_max_height: float = 0.7  # m above the floor; higher things (table tops) are walked under (Go2 ~0.4 m)
    cell_size: float = 0.05  # m, floor grid; an integer multiple of voxel_size
    robot_radius: float = 0.25  # m, obstacle inflation for reachability
    blind_radius: float = 0.8  # m around each pose the camera cannot see (it looks over the body); free to the first obstacle
    initial_extent: float = 20.0  # m, side of the first allocation, centred on the first pose
    grow_step: float = 8.0  # m added on a side when a view reaches past the volume (a copy of the volume: rare)
    frontier_min_cells: int = 8  # smaller clusters are pixel gaps and depth holes, not a way on
    gap_close_radius: float = 0.25  # m; unknown channels narrower than twice this between seen cells are closed
    hole_fill_area: float = 1.0  # m^2; smaller unknown pockets closed in by seen cells may be filled ...
    hole_min_free_border: float = 0.5  # ... when at least this share of their border is free
    goal_snap: float = 0.3  # m a start or goal may be moved to the nearest traversable cell
    self_box_min: tuple[float, float, float] = SELF_BOX_MIN
    self_box_max: tuple[float, float, float] = SELF_BOX_MAX
    parallel: bool = False  # fuse on all cores (numba threads); faster on an idle computer only

    def __post_init__(self) -> None:
        k = self.cell_size / self.voxel_size
        if self.voxel_size <= 0 or abs(k - round(k)) > 1e-6 or round(k) < 1:
            raise ValueError(f"cell_size ({self.cell_size}) must be a positive integer multiple of voxel_size "
                             f"({self.voxel_size})")
        if not 0.0 < self.obstacle_min_height < self.obstacle_max_height:
            raise ValueError("need 0 < obstacle_min_height < obstacle_max_height")
        if self.truncation < self.voxel_size:
            raise ValueError("truncation must be at least one voxel")


@dataclass(frozen=True)
class Frontier:
    """A cluster of free cells next to unknown ones: a way into unseen space."""

    xy: np.ndarray  # (2,) odometry frame, the cluster's centroid
    anchor_xy: np.ndarray  # (2,) the cluster's cell nearest to the centroid (a free cell, unlike the centroid)
    cells: int  # cells in the cluster
    extent_m: float  # largest side of the cluster's bounding box


@dataclass(frozen=True)
class WaypointCheck:
    """Whether a chosen waypoint survives the map, and why not."""

    ok: bool
    reason: str  # "ok", "occupied", "unknown", "unreachable"


@dataclass
class TopDownImage:
    """An RGB image of the floor grid (north up: +y toward the top, +x to the right) and its pixel mapping."""

    rgb: np.ndarray  # (H, W, 3) uint8
    origin: tuple[float, float]  # odometry (x, y) of the image's lower-left corner
    pixels_per_m: float

    def pixel_of(self, xy: Sequence[float] | np.ndarray) -> np.ndarray:
        """Odometry (x, y) -> image (column, row) as float; works on (2,) or (N, 2)."""
        p = np.asarray(xy, float)
        col = (p[..., 0] - self.origin[0]) * self.pixels_per_m
        row = self.rgb.shape[0] - (p[..., 1] - self.origin[1]) * self.pixels_per_m
        return np.stack([col, row], axis=-1)


# ---- kernels -----------------------------------------------------------------------------------------

@njit(cache=True)
def _mask_self(depth, fx, fy, cx, cy, base_T_cam, lo, hi, min_depth):
    """A copy of ``depth`` with the robot's own body (points inside the base-frame box) and too-near
    returns set to 0 (no return)."""
    h, w = depth.shape
    out = depth.copy()
    R, t = base_T_cam[:3, :3], base_T_cam[:3, 3]
    for v in range(h):
        for u in range(w):
            z = depth[v, u]
            if not (z > 0.0) or z < min_depth:  # also NaN
                out[v, u] = 0.0
                continue
            x, y = (u - cx) * z / fx, (v - cy) * z / fy
            inside = True
            for k in range(3):
                p = R[k, 0] * x + R[k, 1] * y + R[k, 2] * z + t[k]
                if p < lo[k] or p > hi[k]:
                    inside = False
                    break
            if inside:
                out[v, u] = 0.0
    return out


def masked_depth(view: View, cfg: VolumetricMapConfig) -> np.ndarray:
    """The view's depth (float32 copy) with the robot's own body (``cfg.self_box_*``, base frame) and
    returns nearer than ``cfg.min_depth`` set to 0: what the map fuses."""
    K = view.intrinsics
    base_T_cam = np.linalg.inv(np.asarray(view.base_pose_odom, float)) @ np.asarray(view.pose_odom, float)
    return _mask_self(np.ascontiguousarray(view.depth, np.float32), K.fx, K.fy, K.cx, K.cy, base_T_cam,
                      np.asarray(cfg.self_box_min, float), np.asarray(cfg.self_box_max, float), cfg.min_depth)


def _integrate_view_py(tsdf, weight, x0, y0, z0, vs, r0, r1, c0, c1, cam_T_odom, fx, fy, cx, cy, depth,
                       min_depth, max_depth, trunc, max_weight):
    """Projective TSDF update of the voxels in rows r0:r1, columns c0:c1 (the view's frustum box)."""
    h, w = depth.shape
    nz = tsdf.shape[2]
    T = cam_T_odom
    z_top = z0 + (nz - 0.5) * vs
    for r in prange(r0, r1):
        y = y0 + (r + 0.5) * vs
        for c in range(c0, c1):
            x = x0 + (c + 0.5) * vs
            ax = T[0, 0] * x + T[0, 1] * y + T[0, 3]
            ay = T[1, 0] * x + T[1, 1] * y + T[1, 3]
            az = T[2, 0] * x + T[2, 1] * y + T[2, 3]
            # depth and the image column are monotonic up a voxel column: skip a column whose two ends
            # are both outside the frustum on the same side (most of the box)
            pz_lo, pz_hi = az + T[2, 2] * (z0 + 0.5 * vs), az + T[2, 2] * z_top
            if (pz_lo < min_depth and pz_hi < min_depth) or (pz_lo > max_depth + trunc and pz_hi > max_depth + trunc):
                continue
            if pz_lo > 0.0 and pz_hi > 0.0:
                u_lo = fx * (ax + T[0, 2] * (z0 + 0.5 * vs)) / pz_lo + cx
                u_hi = fx * (ax + T[0, 2] * z_top) / pz_hi + cx
                if (u_lo < -0.5 and u_hi < -0.5) or (u_lo >= w - 0.5 and u_hi >= w - 0.5):
                    continue
            for k in range(nz):
                z = z0 + (k + 0.5) * vs
                pz = az + T[2, 2] * z
                if pz < min_depth or pz > max_depth + trunc:
                    continue
                u = fx * (ax + T[0, 2] * z) / pz + cx
                v = fy * (ay + T[1, 2] * z) / pz + cy
                if u < -0.5 or v < -0.5 or u >= w - 0.5 or v >= h - 0.5:
                    continue
                d = depth[int(v + 0.5), int(u + 0.5)]
                if d <= 0.0:
                    continue  # no return (hole, the robot's body): nothing learnt
                if d > max_depth:
                    if pz > max_depth:
                        continue
                    sdf = trunc  # a far return: the space in front of max_depth is empty
                else:
                    sdf = d - pz
                    if sdf < -trunc:
                        continue  # occluded
                tval = min(1.0, sdf / trunc)
                wt = weight[r, c, k]
                tsdf[r, c, k] = (tsdf[r, c, k] * wt + tval) / (wt + 1.0)
                weight[r, c, k] = min(wt + 1.0, max_weight)


def _classify_columns_py(tsdf, weight, r0, r1, c0, c1, band_lo, band_hi, low_lo, low_hi, state):
    """Per voxel column: OCCUPIED if a band voxel is just behind a surface, FREE if the layers right
    above the floor were seen empty, UNKNOWN otherwise."""
    for r in prange(r0, r1):
        for c in range(c0, c1):
            s = UNKNOWN
            for k in range(band_lo, band_hi):
                if weight[r, c, k] > 0.0 and tsdf[r, c, k] < 0.0:
                    s = OCCUPIED
                    break
            if s == UNKNOWN:
                for k in range(low_lo, low_hi):
                    if weight[r, c, k] > 0.0 and tsdf[r, c, k] > 0.0:
                        s = FREE
                        break
            state[r, c] = s


# One thread by default: on a busy 2-core computer (the 500 Hz loop beside it) an OpenMP team waits
# for its slowest thread (the parallel kernel once ran 2.6x slower than the serial one under load).
_integrate_view = {False: njit(cache=True)(_integrate_view_py), True: njit(cache=True, parallel=True)(_integrate_view_py)}
_classify_columns = {False: njit(cache=True)(_classify_columns_py),
                     True: njit(cache=True, parallel=True)(_classify_columns_py)}


def _disc(radius_cells: float) -> np.ndarray:
    """A uint8 structuring element: the cells whose centre is within ``radius_cells`` of the middle one."""
    n = int(math.floor(radius_cells + 1e-9))
    yy, xx = np.mgrid[-n:n + 1, -n:n + 1]
    return (yy * yy + xx * xx <= radius_cells * radius_cells + 1e-9).astype(np.uint8)


# ---- the map -----------------------------------------------------------------------------------------

class VolumetricMap:
    """The fused TSDF volume and its floor-plane grid; :meth:`integrate` once per reasoning step."""

    def __init__(self, cfg: VolumetricMapConfig = VolumetricMapConfig()):
        self.cfg = cfg
        vs = cfg.voxel_size
        self._pool = int(round(cfg.cell_size / vs))
        # the volume spans the floor to the band's top: nothing below the floor or above the band is read
        self._nz = int(math.ceil(cfg.obstacle_max_height / vs - 1e-9))
        self._z0 = cfg.floor_z
        height = self._z0 + (np.arange(self._nz) + 0.5) * vs - cfg.floor_z  # layer centres above the floor
        band = np.flatnonzero((height >= cfg.obstacle_min_height) & (height <= cfg.obstacle_max_height))
        low = np.flatnonzero((height > 0.0) & (height < cfg.obstacle_min_height))
        self._band = (int(band[0]), int(band[-1]) + 1)
        self._low = (int(low[0]), int(low[-1]) + 1) if len(low) else (int(band[0]), int(band[0]) + 1)
        self._origin: tuple[float, float] | None = None  # (x0, y0) of voxel column (0, 0)'s lower-left corner
        self._tsdf = np.ones((0, 0, self._nz), np.float32)
        self._weight = np.zeros((0, 0, self._nz), np.float32)
        self._state = np.zeros((0, 0), np.int8)  # per voxel column, before the blind discs
        self._walked = np.zeros((0, 0), bool)  # the blind discs around the poses, free unless occupied
        self.poses: list[np.ndarray] = []  # (2,) base xy at each integrated step
        self.revision = 0  # bumps on every integrate: cached floor products are recomputed after it
        self._cache: dict[str, object] = {}

    # ---- fusion --------------------------------------------------------------------------------------
    def integrate(self, views: Sequence[View]) -> None:
        """Fuse one step's views (:func:`~talk2escape.robot.capture.capture_views`; dropped frames are
        skipped) with their estimated poses, and mark the robot's blind disc at ``views[0]``'s base pose."""
        if not views:
            return
        cfg = self.cfg
        usable = [v for v in views if not v.frame.dropped]
        base_xy = np.asarray(views[0].base_pose_odom, float)[:2, 3].copy()
        if self._origin is None:
            half = cfg.initial_extent / 2
            self._allocate(base_xy[0] - half, base_xy[1] - half, cfg.initial_extent, cfg.initial_extent)
        work = []  # (view, masked depth, xy box)
        for view in usable:
            depth = masked_depth(view, cfg)
            box = self._touched_xy_box(view, depth)
            if box is not None:
                self._ensure_covers(*box)
                work.append((view, depth, box))
        boxes = [box for _, _, box in work]
        self._ensure_covers(base_xy[0] - cfg.blind_radius, base_xy[0] + cfg.blind_radius,
                            base_xy[1] - cfg.blind_radius, base_xy[1] + cfg.blind_radius)
        x0, y0 = self._origin
        vs = cfg.voxel_size
        for view, depth, box in work:
            K = view.intrinsics
            pose = np.asarray(view.pose_odom, float)
            r0, r1, c0, c1 = self._cell_window(*box)
            fuse = _integrate_view[cfg.parallel]
            fuse(self._tsdf, self._weight, x0, y0, self._z0, vs, r0, r1, c0, c1, np.linalg.inv(pose),
                 K.fx, K.fy, K.cx, K.cy, depth, cfg.min_depth, cfg.max_depth, cfg.truncation, cfg.max_weight)
        if boxes:  # re-classify the columns this step may have changed
            b = np.array(boxes)
            r0, r1, c0, c1 = self._cell_window(b[:, 0].min(), b[:, 1].max(), b[:, 2].min(), b[:, 3].max())
            classify = _classify_columns[cfg.parallel]
            classify(self._tsdf, self._weight, r0, r1, c0, c1, *self._band, *self._low, self._state)
        self._mark_blind_disc(base_xy)
        self.poses.append(base_xy)
        self.revision += 1
        self._cache.clear()

    def _touched_xy_box(self, view: View, depth: np.ndarray) -> tuple[float, float, float, float] | None:
        """(xmin, xmax, ymin, ymax) of what the view can change: the camera and its returns (cut at
        max_depth) plus the truncation band, from every 4th pixel plus a margin; None if it saw nothing.
        Bounded by the returns, not the frustum, so that views into a wall do not grow the volume."""
        cfg = self.cfg
        K = view.intrinsics
        d = depth[::4, ::4]
        v, u = np.nonzero(d > 0)
        if not len(v):
            return None
        z = np.minimum(d[v, u], cfg.max_depth) + cfg.truncation
        rays = np.stack([(u * 4 - K.cx) / K.fx * z, (v * 4 - K.cy) / K.fy * z, z], axis=1)
        T = np.asarray(view.pose_odom, float)
        pts = np.vstack([rays @ T[:3, :3].T + T[:3, 3], T[None, :3, 3]])
        margin = cfg.truncation + 4 * cfg.voxel_size
        return (float(pts[:, 0].min() - margin), float(pts[:, 0].max() + margin),
                float(pts[:, 1].min() - margin), float(pts[:, 1].max() + margin))

    def _allocate(self, x0: float, y0: float, width: float, depth: float) -> None:
        vs = self.cfg.voxel_size
        # the origin sits on the voxel lattice, so that growing never shifts a voxel
        self._origin = (math.floor(x0 / vs) * vs, math.floor(y0 / vs) * vs)
        nx, ny = int(math.ceil(width / vs)), int(math.ceil(depth / vs))
        ny -= ny % -self._pool  # whole floor cells
        nx -= nx % -self._pool
        self._tsdf = np.ones((ny, nx, self._nz), np.float32)
        self._weight = np.zeros((ny, nx, self._nz), np.float32)
        self._state = np.zeros((ny, nx), np.int8)
        self._walked = np.zeros((ny, nx), bool)

    def _ensure_covers(self, xmin: float, xmax: float, ymin: float, ymax: float) -> None:
        """Grow the volume (by whole ``grow_step`` strips) until it covers the box."""
        vs, step = self.cfg.voxel_size, self.cfg.grow_step
        x0, y0 = self._origin
        ny, nx = self._state.shape
        grow = int(round(step / vs))
        grow -= grow % -self._pool
        pads = [0, 0, 0, 0]  # rows before, rows after, columns before, columns after
        while y0 - pads[0] * vs > ymin:
            pads[0] += grow
        while y0 + (ny + pads[1]) * vs < ymax:
            pads[1] += grow
        while x0 - pads[2] * vs > xmin:
            pads[2] += grow
        while x0 + (nx + pads[3]) * vs < xmax:
            pads[3] += grow
        if not any(pads):
            return
        rows, cols = (pads[0], pads[1]), (pads[2], pads[3])
        self._tsdf = np.pad(self._tsdf, (rows, cols, (0, 0)), constant_values=1.0)
        self._weight = np.pad(self._weight, (rows, cols, (0, 0)))
        self._state = np.pad(self._state, (rows, cols))
        self._walked = np.pad(self._walked, (rows, cols))
        self._origin = (x0 - pads[2] * vs, y0 - pads[0] * vs)

    def _cell_window(self, xmin: float, xmax: float, ymin: float, ymax: float) -> tuple[int, int, int, int]:
        """Voxel rows r0:r1 and columns c0:c1 covering the box, clipped to the volume."""
        vs = self.cfg.voxel_size
        x0, y0 = self._origin
        ny, nx = self._state.shape
        c0 = max(0, int(math.floor((xmin - x0) / vs)))
        c1 = min(nx, int(math.ceil((xmax - x0) / vs)) + 1)
        r0 = max(0, int(math.floor((ymin - y0) / vs)))
        r1 = min(ny, int(math.ceil((ymax - y0) / vs)) + 1)
        return r0, r1, c0, c1

    def _mark_blind_disc(self, xy: np.ndarray) -> None:
        """The disc the camera cannot see around the robot is free, as far as it is connected to the
        robot without crossing an obstacle (it never leaks through a wall beside the robot)."""
        rad = self.cfg.blind_radius
        r0, r1, c0, c1 = self._cell_window(xy[0] - rad, xy[0] + rad, xy[1] - rad, xy[1] + rad)
        vs = self.cfg.voxel_size
        x0, y0 = self._origin
        yy = y0 + (np.arange(r0, r1) + 0.5) * vs
        xx = x0 + (np.arange(c0, c1) + 0.5) * vs
        disc = (yy[:, None] - xy[1]) ** 2 + (xx[None, :] - xy[0]) ** 2 <= rad * rad
        open_ = disc & (self._state[r0:r1, c0:c1] != OCCUPIED)
        labels, _ = ndimage.label(open_)
        rr = int(np.clip(math.floor((xy[1] - y0) / vs) - r0, 0, r1 - r0 - 1))
        cc = int(np.clip(math.floor((xy[0] - x0) / vs) - c0, 0, c1 - c0 - 1))
        if labels[rr, cc]:
            self._walked[r0:r1, c0:c1] |= labels == labels[rr, cc]

    # ---- the floor grid ----------------------------------------------------------------------------
    @property
    def origin(self) -> tuple[float, float]:
        """Odometry (x, y) of the floor grid's lower-left corner (cell (0, 0) covers [x0, x0 + cell))."""
        if self._origin is None:
            raise RuntimeError("the map is empty: integrate a step first")
        return self._origin

    @property
    def cell_size(self) -> float:
        return self.cfg.cell_size

    def occupancy_grid(self) -> np.ndarray:
        """(H, W) int8 floor grid, rows = +y, columns = +x from :attr:`origin`: UNKNOWN, FREE or OCCUPIED."""
        if "grid" not in self._cache:
            state = self._state.copy()
            state[self._walked & (state != OCCUPIED)] = FREE
            self._close_view_gaps(state)
            self._fill_seen_around_holes(state)
            k = self._pool
            if k > 1:  # a floor cell is occupied if any column in it is, else free if any is free
                h, w = state.shape
                blocks = state.reshape(h // k, k, w // k, k)
                occ = (blocks == OCCUPIED).any(axis=(1, 3))
                free = (blocks == FREE).any(axis=(1, 3))
                state = np.where(occ, OCCUPIED, np.where(free, FREE, UNKNOWN)).astype(np.int8)
            self._cache["grid"] = state
        return self._cache["grid"]  # type: ignore[return-value]

    def _close_view_gaps(self, state: np.ndarray) -> None:
        """Close unknown channels narrower than ``2 gap_close_radius`` between seen cells: the wedges
        between two neighbouring views of a sweep and the shadows of chair legs. A closed cell next
        to an occupied one continues that obstacle (the stretch of wall inside a wedge), the others
        are free."""
        r = int(round(self.cfg.gap_close_radius / self.cfg.voxel_size))
        if r < 1:
            return
        known = (state != UNKNOWN).astype(np.uint8)
        closed = cv2.morphologyEx(known, cv2.MORPH_CLOSE, _disc(r), borderType=cv2.BORDER_REPLICATE)
        gap = (closed > 0) & (known == 0)
        if not gap.any():
            return
        near_obstacle = cv2.dilate((state == OCCUPIED).astype(np.uint8), _disc(2)) > 0
        state[gap & near_obstacle] = OCCUPIED
        state[gap & ~near_obstacle] = FREE

    def _fill_seen_around_holes(self, state: np.ndarray) -> None:
        """Unknown pockets that the seen space closes in -- the floor the robot's own head hides from
        the front view, the shadow of a pillar -- become free when small and bordered mostly by free
        cells (a cabinet's inside, walled in by its occupied faces, stays unknown). They are floor the
        robot saw all around, and no way into unseen space."""
        cfg = self.cfg
        labels, n = ndimage.label(state == UNKNOWN)
        if n < 2:
            return
        edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        area = np.bincount(labels.ravel(), minlength=n + 1) * cfg.voxel_size ** 2
        small = (area <= cfg.hole_fill_area) & ~np.isin(np.arange(n + 1), edge)
        small[0] = False
        if not small.any():
            return
        # each pocket's border: the seen cells next to it, and how many of them are free
        pockets = np.where(small[labels], labels, 0).astype(np.float32)  # label ids are exact in float32
        grown = cv2.dilate(pockets, np.ones((3, 3), np.uint8)).astype(np.int64)
        border = (labels == 0) & (grown > 0)
        free_border = np.bincount(grown[border], weights=(state[border] == FREE), minlength=n + 1)
        all_border = np.bincount(grown[border], minlength=n + 1)
        fill = small & (free_border >= cfg.hole_min_free_border * np.maximum(all_border, 1))
        state[fill[labels]] = FREE

    def xy_to_cell(self, xy: Sequence[float] | np.ndarray) -> np.ndarray:
        """Odometry (x, y) -> integer (row, col) of the floor grid; works on (2,) or (N, 2). Not clipped."""
        p = np.asarray(xy, float)
        x0, y0 = self.origin
        col = np.floor((p[..., 0] - x0) / self.cell_size).astype(np.int64)
        row = np.floor((p[..., 1] - y0) / self.cell_size).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def cell_to_xy(self, rc: Sequence[int] | np.ndarray) -> np.ndarray:
        """(row, col) -> odometry (x, y) of the cell centre; works on (2,) or (N, 2)."""
        c = np.asarray(rc, float)
        x0, y0 = self.origin
        return np.stack([x0 + (c[..., 1] + 0.5) * self.cell_size, y0 + (c[..., 0] + 0.5) * self.cell_size], axis=-1)

    def state_at(self, xy: Sequence[float] | np.ndarray) -> np.ndarray | int:
        """The grid code at odometry (x, y) (UNKNOWN outside the grid); works on (2,) or (N, 2)."""
        grid = self.occupancy_grid()
        rc = self.xy_to_cell(xy)
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < grid.shape[0]) & (rc[..., 1] >= 0) & (rc[..., 1] < grid.shape[1])
        rcc = np.clip(rc, 0, np.array(grid.shape) - 1)
        out = np.where(inside, grid[rcc[..., 0], rcc[..., 1]], UNKNOWN).astype(np.int8)
        return int(out) if out.ndim == 0 else out

    def is_free(self, xy: Sequence[float] | np.ndarray) -> np.ndarray | bool:
        """True where the point lies on a free cell (not inflated); works on (2,) or (N, 2)."""
        s = self.state_at(xy)
        return bool(s == FREE) if np.ndim(s) == 0 else s == FREE

    def traversable(self) -> np.ndarray:
        """(H, W) bool: free cells at least ``robot_radius`` from every occupied cell (cell centres)."""
        if "traversable" not in self._cache:
            grid = self.occupancy_grid()
            # blocked: cells whose centre lies within robot_radius of an occupied cell's centre
            blocked = cv2.dilate((grid == OCCUPIED).astype(np.uint8), _disc(self.cfg.robot_radius / self.cell_size))
            trav = (grid == FREE) & (blocked == 0)
            self._cache["traversable"] = trav
        return self._cache["traversable"]  # type: ignore[return-value]

    def _components(self) -> np.ndarray:
        if "components" not in self._cache:
            # 4-connected: the same connectivity as a grid path that cuts no corner (navigation.geodesic)
            self._cache["components"] = ndimage.label(self.traversable())[0]
        return self._cache["components"]  # type: ignore[return-value]

    def _snap(self, xy: Sequence[float]) -> tuple[int, int] | None:
        """The traversable cell nearest to ``xy`` within ``goal_snap`` (None: none that close)."""
        trav = self.traversable()
        r, c = (int(v) for v in self.xy_to_cell(np.asarray(xy, float)[:2]))
        n = int(math.ceil(self.cfg.goal_snap / self.cell_size))
        r0, r1 = max(0, r - n), min(trav.shape[0], r + n + 1)
        c0, c1 = max(0, c - n), min(trav.shape[1], c + n + 1)
        if r0 >= r1 or c0 >= c1:
            return None
        rows, cols = np.nonzero(trav[r0:r1, c0:c1])
        if not len(rows):
            return None
        d2 = (rows + r0 - r) ** 2 + (cols + c0 - c) ** 2
        k = int(np.argmin(d2))
        if d2[k] * self.cell_size ** 2 > self.cfg.goal_snap ** 2 + 1e-9:
            return None
        return int(rows[k] + r0), int(cols[k] + c0)

    def reachable(self, start_xy: Sequence[float], goal_xy: Sequence[float]) -> bool:
        """A path over free cells, clear of the inflated obstacles, joins the two points (each may be
        moved up to ``goal_snap`` onto such a cell: the robot stands near walls, frontiers end at them)."""
        a, b = self._snap(start_xy), self._snap(goal_xy)
        if a is None or b is None:
            return False
        labels = self._components()
        return bool(labels[a] != 0 and labels[a] == labels[b])

    def check_waypoint(self, robot_xy: Sequence[float], goal_xy: Sequence[float]) -> WaypointCheck:
        """Reject a waypoint the map knows to be occupied, or that no free path reaches."""
        state = self.state_at(np.asarray(goal_xy, float)[:2])
        if state == OCCUPIED:
            return WaypointCheck(False, "occupied")
        if self.reachable(robot_xy, goal_xy):
            return WaypointCheck(True, "ok")
        return WaypointCheck(False, "unknown" if state == UNKNOWN else "unreachable")

    def frontiers(self) -> list[Frontier]:
        """Clusters (8-connected) of free cells with an unknown 4-neighbour, largest first; clusters under
        ``frontier_min_cells`` are dropped."""
        if "frontiers" in self._cache:
            return list(self._cache["frontiers"])  # type: ignore[arg-type]
        grid = self.occupancy_grid()
        unknown = np.pad(grid == UNKNOWN, 1, constant_values=True)  # beyond the grid is unknown
        near_unknown = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
        labels, n = ndimage.label((grid == FREE) & near_unknown, structure=np.ones((3, 3), bool))
        out = []
        if n:
            rows, cols = np.nonzero(labels)
            ids = labels[rows, cols]
            order = np.argsort(ids, kind="stable")
            rows, cols, ids = rows[order], cols[order], ids[order]
            starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
            for s, e in zip(starts, np.r_[starts[1:], len(ids)]):
                if e - s < self.cfg.frontier_min_cells:
                    continue
                rc = np.column_stack([rows[s:e], cols[s:e]])
                xy = self.cell_to_xy(rc)
                centroid = xy.mean(axis=0)
                anchor = xy[int(np.argmin(np.sum((xy - centroid) ** 2, axis=1)))]
                extent = float(np.max((rc.max(axis=0) - rc.min(axis=0) + 1) * self.cell_size))
                out.append(Frontier(xy=centroid, anchor_xy=anchor, cells=int(e - s), extent_m=extent))
        out.sort(key=lambda f: -f.cells)
        self._cache["frontiers"] = out
        return list(out)

    # ---- picture ------------------------------------------------------------------------------------
    def top_down_image(self, pixels_per_m: float = 40.0, margin_m: float = 0.5, crop: bool = True,
                       frontiers: bool = True, trajectory: bool = True) -> TopDownImage:
        """The floor grid as an RGB image (unknown grey, free white, occupied black), frontier cells in
        blue, the visited poses in orange; cropped to the known area plus ``margin_m``."""
        grid = self.occupancy_grid()
        rgb = np.empty(grid.shape + (3,), np.uint8)
        rgb[:] = _RGB_UNKNOWN
        rgb[grid == FREE] = _RGB_FREE
        rgb[grid == OCCUPIED] = _RGB_OCCUPIED
        if frontiers:
            unknown = np.pad(grid == UNKNOWN, 1, constant_values=True)
            edge = (grid == FREE) & (unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:])
            rgb[edge] = _RGB_FRONTIER
        r0, c0 = 0, 0
        if crop and (grid != UNKNOWN).any():
            rows, cols = np.nonzero(grid != UNKNOWN)
            m = int(math.ceil(margin_m / self.cell_size))
            r0, r1 = max(0, rows.min() - m), min(grid.shape[0], rows.max() + m + 1)
            c0, c1 = max(0, cols.min() - m), min(grid.shape[1], cols.max() + m + 1)
            rgb = rgb[r0:r1, c0:c1]
        scale = pixels_per_m * self.cell_size
        h, w = rgb.shape[:2]
        img = cv2.resize(np.ascontiguousarray(rgb[::-1]), (max(1, round(w * scale)), max(1, round(h * scale))),
                         interpolation=cv2.INTER_NEAREST)
        x0, y0 = self.origin
        out = TopDownImage(rgb=img, origin=(x0 + c0 * self.cell_size, y0 + r0 * self.cell_size),
                           pixels_per_m=img.shape[1] / (w * self.cell_size))
        if trajectory and len(self.poses) > 1:
            pts = np.round(out.pixel_of(np.array(self.poses))).astype(np.int32)
            cv2.polylines(out.rgb, [pts.reshape(-1, 1, 2)], False, _RGB_TRAJECTORY, 1, cv2.LINE_AA)
        return out
