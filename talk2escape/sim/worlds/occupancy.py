"""Ground-truth occupancy grids rasterised from a :class:`~talk2escape.sim.worlds.layout.Layout`.

Walls, door jambs and every furniture footprint with ``blocks=True`` are occupied; so is everything
outside the house. The grid is then inflated by the robot radius for planning (see
:mod:`talk2escape.navigation.geodesic`).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Iterable

import numpy as np

from talk2escape.navigation.geodesic import DEFAULT_ROBOT_RADIUS, GeodesicMap, OccupancyGrid, inflate
from talk2escape.sim.worlds.layout import Furniture, Layout, door_jamb_rects

DEFAULT_RESOLUTION = 0.05
MARGIN = 0.5  # m of (occupied) border around the house


def _fill_rect(occ: np.ndarray, origin: tuple[float, float], res: float,
               rect: tuple[float, float, float, float]) -> None:
    """Occupy every cell whose area overlaps the (xmin, xmax, ymin, ymax) rectangle."""
    xmin, xmax, ymin, ymax = rect
    h, w = occ.shape
    c0 = max(0, int(math.floor((xmin - origin[0]) / res + 1e-9)))
    c1 = min(w, int(math.ceil((xmax - origin[0]) / res - 1e-9)))
    r0 = max(0, int(math.floor((ymin - origin[1]) / res + 1e-9)))
    r1 = min(h, int(math.ceil((ymax - origin[1]) / res - 1e-9)))
    if c1 > c0 and r1 > r0:
        occ[r0:r1, c0:c1] = True


def _fill_disk(occ: np.ndarray, origin: tuple[float, float], res: float, cx: float, cy: float, r: float) -> None:
    h, w = occ.shape
    c0 = max(0, int(math.floor((cx - r - origin[0]) / res)))
    c1 = min(w, int(math.ceil((cx + r - origin[0]) / res)))
    r0 = max(0, int(math.floor((cy - r - origin[1]) / res)))
    r1 = min(h, int(math.ceil((cy + r - origin[1]) / res)))
    if c1 <= c0 or r1 <= r0:
        return
    xs = origin[0] + (np.arange(c0, c1) + 0.5) * res
    ys = origin[1] + (np.arange(r0, r1) + 0.5) * res
    # a cell is hit when its nearest point to the centre lies inside the disk
    dx = np.maximum(np.abs(xs - cx) - res / 2, 0.0)
    dy = np.maximum(np.abs(ys - cy) - res / 2, 0.0)
    occ[r0:r1, c0:c1] |= (dy[:, None] ** 2 + dx[None, :] ** 2) <= r * r


def rasterize(layout: Layout, resolution: float = DEFAULT_RESOLUTION,
              furniture: Iterable[Furniture] | None = None, include_outside: bool = True) -> OccupancyGrid:
    """The layout's occupancy grid (not inflated)."""
    origin = (-MARGIN, -MARGIN)
    w = int(math.ceil((layout.width + 2 * MARGIN) / resolution))
    h = int(math.ceil((layout.depth + 2 * MARGIN) / resolution))
    occ = np.zeros((h, w), dtype=bool)
    if include_outside:
        xs = origin[0] + (np.arange(w) + 0.5) * resolution
        ys = origin[1] + (np.arange(h) + 0.5) * resolution
        inside_x = (xs > 0) & (xs < layout.width)
        inside_y = (ys > 0) & (ys < layout.depth)
        occ |= ~(inside_y[:, None] & inside_x[None, :])
    for wall in layout.walls:
        _fill_rect(occ, origin, resolution, wall.box)
    for d in layout.doors:
        for rect in door_jamb_rects(d):
            _fill_rect(occ, origin, resolution, rect)
    for f in layout.furniture if furniture is None else furniture:
        if not f.blocks:
            continue
        if f.label in ("plant", "lamp") and abs(f.hx - f.hy) < 1e-9:
            _fill_disk(occ, origin, resolution, f.x, f.y, f.hx)
        else:
            _fill_rect(occ, origin, resolution, f.footprint_world)
    return OccupancyGrid(occ, origin, resolution)


@lru_cache(maxsize=16)
def _cached(layout: Layout, resolution: float, radius: float) -> GeodesicMap:
    return GeodesicMap(inflate(rasterize(layout, resolution), radius))


def geodesic_map(layout: Layout, resolution: float = DEFAULT_RESOLUTION,
                 radius: float = DEFAULT_ROBOT_RADIUS) -> GeodesicMap:
    """Geodesic queries on the layout's grid inflated by ``radius`` (cached per layout)."""
    return _cached(layout, float(resolution), float(radius))
