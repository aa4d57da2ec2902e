"""Occupancy-grid geometry: inflation, geodesic distances and shortest paths.

Pure numpy/scipy, world-agnostic: it knows nothing about houses or MuJoCo, so agents and metrics can
use it on any occupancy grid (the worlds layer builds ground-truth grids from its floor plans).

Conventions
-----------
* A grid cell ``(row, col)`` covers ``x in [x0 + col*res, x0 + (col+1)*res)`` and
  ``y in [y0 + row*res, y0 + (row+1)*res)``; ``origin = (x0, y0)`` is the world position of the
  lower-left corner of cell (0, 0). Rows grow with +y, columns with +x.
* ``occupied[row, col]`` is True where the cell is blocked.
* Geodesic distances are computed by Dijkstra on the 8-connected grid of free cells (steps of
  ``res`` and ``sqrt(2) res``; a diagonal step is only allowed when both cells it cuts past are free),
  then the cell path is shortened by line-of-sight "string pulling". The returned distance is the
  length of that shortened polyline, so it is exactly Euclidean when the two points see each other
  (e.g. in an empty room) and within a few percent of the true any-angle shortest path otherwise.
  It is never below the Euclidean distance.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

DEFAULT_ROBOT_RADIUS = 0.25  # m; Go2 body is ~0.70 x 0.31 m, it turns in place, legs swing a bit wider


@dataclass(frozen=True)
class OccupancyGrid:
    occupied: np.ndarray  # (H, W) bool
    origin: tuple[float, float]  # world (x, y) of the lower-left corner of cell (0, 0)
    resolution: float  # m per cell

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied, dtype=bool)
        if occ.ndim != 2:
            raise ValueError(f"occupied must be 2-D, got shape {occ.shape}")
        if not self.resolution > 0:
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def free(self) -> np.ndarray:
        return ~self.occupied

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) in metres."""
        h, w = self.shape
        x0, y0 = self.origin
        return x0, x0 + w * self.resolution, y0, y0 + h * self.resolution

    # ---- world <-> cell -------------------------------------------------------------------------
    def world_to_cell(self, xy: Sequence[float] | np.ndarray) -> np.ndarray:
        """World (x, y) -> integer (row, col); works on (2,) or (N, 2). Not clipped to the grid."""
        p = np.asarray(xy, dtype=float)
        col = np.floor((p[..., 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((p[..., 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def cell_to_world(self, rc: Sequence[int] | np.ndarray) -> np.ndarray:
        """(row, col) -> world (x, y) of the cell centre; works on (2,) or (N, 2)."""
        c = np.asarray(rc, dtype=float)
        x = self.origin[0] + (c[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (c[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def in_bounds(self, rc: Sequence[int] | np.ndarray) -> np.ndarray | bool:
        c = np.asarray(rc)
        h, w = self.shape
        ok = (c[..., 0] >= 0) & (c[..., 0] < h) & (c[..., 1] >= 0) & (c[..., 1] < w)
        return bool(ok) if ok.ndim == 0 else ok

    def is_free(self, xy: Sequence[float] | np.ndarray) -> np.ndarray | bool:
        """True where the world point lies in a free cell (outside the grid counts as occupied)."""
        rc = self.world_to_cell(xy)
        inside = np.asarray(self.in_bounds(rc))
        out = np.zeros(inside.shape, dtype=bool)
        rcc = np.clip(rc, 0, np.array(self.shape) - 1)
        out[inside] = ~self.occupied[rcc[..., 0], rcc[..., 1]][inside]
        return bool(out) if out.ndim == 0 else out

    def inflate(self, radius: float = DEFAULT_ROBOT_RADIUS) -> "OccupancyGrid":
        return inflate(self, radius)


def inflate(grid: OccupancyGrid, radius: float = DEFAULT_ROBOT_RADIUS) -> OccupancyGrid:
    """Block every cell whose centre lies within ``radius`` of an occupied cell's centre.

    Cells outside the grid are treated as free, so give the grid a border of walls (or margin).
    """
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    if radius == 0 or not grid.occupied.any():
        return OccupancyGrid(grid.occupied.copy(), grid.origin, grid.resolution)
    dist = ndimage.distance_transform_edt(~grid.occupied) * grid.resolution
    return OccupancyGrid(dist <= radius + 1e-9, grid.origin, grid.resolution)


def nearest_free(grid: OccupancyGrid, xy: Sequence[float]) -> np.ndarray:
    """The world centre of the free cell nearest to ``xy`` (``xy`` itself if it is free)."""
    p = np.asarray(xy, dtype=float)[:2]
    if grid.is_free(p):
        return p.copy()
    if not grid.free.any():
        raise ValueError("the grid has no free cell")
    centres = grid.cell_to_world(np.argwhere(grid.free))
    return centres[int(np.argmin(np.sum((centres - p) ** 2, axis=1)))]


def line_of_sight(grid: OccupancyGrid, a: Sequence[float], b: Sequence[float]) -> bool:
    """True when the straight segment a-b crosses only free cells (sampled at res/4)."""
    a = np.asarray(a, dtype=float)[:2]
    b = np.asarray(b, dtype=float)[:2]
    n = max(2, int(math.ceil(np.linalg.norm(b - a) / (grid.resolution * 0.25))) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return bool(np.all(grid.is_free(a + t * (b - a))))


def string_pull(grid: OccupancyGrid, pts: np.ndarray) -> np.ndarray:
    """Greedy line-of-sight shortening of a free polyline (keeps first and last points)."""
    pts = np.asarray(pts, dtype=float)
    if len(pts) <= 2:
        return pts.copy()
    out = [pts[0]]
    i = 0
    n = len(pts)
    while i < n - 1:
        if line_of_sight(grid, pts[i], pts[-1]):
            out.append(pts[-1])
            break
        # farthest j reachable in a straight line, found by exponential then binary search on
        # the first failure (visibility along a shortest path is almost always monotone)
        lo, step = i + 1, 1
        while lo + step < n and line_of_sight(grid, pts[i], pts[lo + step]):
            lo += step
            step *= 2
        hi = min(n - 1, lo + step)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if line_of_sight(grid, pts[i], pts[mid]):
                lo = mid
            else:
                hi = mid
        out.append(pts[lo])
        i = lo
    return np.array(out)


def path_length(path: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Sum of Euclidean steps of a polyline (N, 2|3)."""
    p = np.asarray(path, dtype=float)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def resample_path(path: np.ndarray | Sequence[Sequence[float]], step: float) -> np.ndarray:
    """Points every ``step`` metres along a polyline, always keeping its first and last point."""
    p = np.asarray(path, dtype=float)
    if len(p) < 2:
        return p.copy()
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total == 0:
        return p[:1].copy()
    n = int(math.floor(total / step + 1e-9))
    ts = np.concatenate([np.arange(n + 1) * step, [total]])
    ts = ts[np.concatenate([np.diff(ts) > 1e-9, [True]])]
    return np.stack([np.interp(ts, s, p[:, k]) for k in range(p.shape[1])], axis=1)


def _grid_graph(free: np.ndarray, res: float) -> tuple[csr_matrix, np.ndarray]:
    """8-connected graph over free cells (no corner cutting). Returns (graph, node index map)."""
    h, w = free.shape
    index = -np.ones((h, w), dtype=np.int64)
    cells = np.flatnonzero(free)
    index.flat[cells] = np.arange(cells.size)
    rows, cols, costs = [], [], []
    diag = res * math.sqrt(2.0)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), h - max(0, dr)
        c0, c1 = max(0, -dc), w - max(0, dc)
        a = free[r0:r1, c0:c1]
        b = free[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        ok = a & b
        if dr and dc:  # diagonal: both orthogonal neighbours must be free too
            ok &= free[r0 + dr:r1 + dr, c0:c1] & free[r0:r1, c0 + dc:c1 + dc]
        rr, cc = np.nonzero(ok)
        rr, cc = rr + r0, cc + c0
        u = index[rr, cc]
        v = index[rr + dr, cc + dc]
        cost = diag if (dr and dc) else res
        rows += [u, v]
        cols += [v, u]
        costs.append(np.full(2 * u.size, cost))
    n = cells.size
    graph = csr_matrix(
        (np.concatenate(costs) if costs else np.zeros(0), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n, n),
    )
    return graph, index


class GeodesicMap:
    """Geodesic queries on one (already inflated) occupancy grid, with Dijkstra trees cached per goal.

    Points that fall on blocked cells are snapped to the nearest free cell first (like habitat snaps
    points to its navmesh); points in a region disconnected from the goal get ``inf``
    (:meth:`distance_from_anywhere` measures those by the way out of their region instead).
    """

    def __init__(self, grid: OccupancyGrid, cache_size: int = 32):
        self.grid = grid
        self._graph, self._index = _grid_graph(grid.free, grid.resolution)
        self._cells = np.argwhere(grid.free)  # node -> (row, col)
        self._cache: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._cache_size = cache_size

    # ---- internals ------------------------------------------------------------------------------
    def _snap(self, xy: Sequence[float]) -> tuple[np.ndarray, int]:
        p = nearest_free(self.grid, xy)
        r, c = self.grid.world_to_cell(p)
        return p, int(self._index[r, c])

    def _tree(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        if node in self._cache:
            self._cache.move_to_end(node)
            return self._cache[node]
        dist, pred = dijkstra(self._graph, directed=False, indices=node, return_predecessors=True)
        self._cache[node] = (dist, pred)
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return dist, pred

    # ---- queries --------------------------------------------------------------------------------
    def field(self, goal: Sequence[float]) -> np.ndarray:
        """Grid-path (8-connected, not string-pulled) distance from every cell to ``goal``; inf where
        blocked or unreachable. Cheap, an upper bound of :meth:`distance`; use it for maps and planning."""
        _, g = self._snap(goal)
        dist, _ = self._tree(g)
        out = np.full(self.grid.shape, np.inf)
        out[self._cells[:, 0], self._cells[:, 1]] = dist
        return out

    def reachable(self, a: Sequence[float], b: Sequence[float]) -> bool:
        _, na = self._snap(a)
        _, nb = self._snap(b)
        return bool(np.isfinite(self._tree(nb)[0][na]))

    def path(self, start: Sequence[float], goal: Sequence[float], smooth: bool = True) -> np.ndarray:
        """Shortest path start -> goal as an (N, 2) world polyline (empty (0, 2) if unreachable).

        ``smooth=True`` returns the string-pulled polyline (corner points only); ``False`` the cell
        centres of the 8-connected path.
        """
        ps, ns = self._snap(start)
        pg, ng = self._snap(goal)
        _, pred = self._tree(ng)
        if ns != ng and pred[ns] < 0:
            return np.zeros((0, 2))
        nodes = [ns]
        while nodes[-1] != ng:
            nodes.append(int(pred[nodes[-1]]))
        pts = self.grid.cell_to_world(self._cells[np.array(nodes)])
        pts[0], pts[-1] = ps, pg
        if len(pts) == 1:
            pts = np.array([ps, pg])
        return self.string_pull(pts) if smooth else pts

    def distance(self, a: Sequence[float], b: Sequence[float]) -> float:
        """Geodesic distance between two world points (length of the string-pulled shortest path)."""
        pa, _ = self._snap(a)
        pb, _ = self._snap(b)
        if line_of_sight(self.grid, pa, pb):
            return float(np.linalg.norm(pb - pa))
        p = self.path(pa, pb, smooth=True)
        return path_length(p) if len(p) else math.inf

    def distance_from_anywhere(self, a: Sequence[float], b: Sequence[float]) -> float:
        """:meth:`distance`, also from a point the inflated grid cuts off from ``b``: the straight way out to the
        nearest cell that reaches ``b``, plus the geodesic from there. A walking robot gets where the planning
        grid does not go (squeezed past furniture into a pocket, pushed, slipped); its distance to the goal is
        still finite, and a metric over episodes (NE) must not turn into inf for one of them."""
        d = self.distance(a, b)
        if math.isfinite(d):
            return d
        _, nb = self._snap(b)
        reach = np.isfinite(self._tree(nb)[0])
        if not reach.any():
            return math.inf
        p = np.asarray(a, float)[:2]
        centres = self.grid.cell_to_world(self._cells[reach])
        q = centres[int(np.argmin(np.sum((centres - p) ** 2, axis=1)))]
        return float(np.linalg.norm(q - p)) + self.distance(q, b)

    def distances_to(self, points: Iterable[Sequence[float]], goal: Sequence[float]) -> np.ndarray:
        return np.array([self.distance(p, goal) for p in points])

    def string_pull(self, pts: np.ndarray) -> np.ndarray:
        """Greedy line-of-sight shortening of a free polyline on this map's grid."""
        return string_pull(self.grid, pts)
