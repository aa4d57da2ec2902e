"""Procedural multi-room houses from a seed.

Plan: a living room across the west end of the house, a hallway running east from it, and 4-5 rooms
(kitchen, two bedrooms, bathroom, office) on both sides of the hallway, each with a doorway onto it (the
kitchen next to the living room also opens into it). Furniture is composed of primitives and placed
against walls or free-standing, never in front of a doorway, and every placement is checked to keep the
room's free space connected for a robot of radius 0.25 m.

Perceptual aliasing: most seeds (see :func:`generate_layout`) put two identical bedrooms side by side
on one side of the hallway -- same size, same door position and frame colour, same bed, lamp, wardrobe
and rug -- so "the bedroom with the blue bed" matches two rooms.

The result is a plain-data :class:`~talk2escape.sim.worlds.layout.Layout`; :class:`HouseWorld` adds it
to an MjSpec and gives its occupancy grid and geodesic map.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import mujoco
import numpy as np
from scipy import ndimage

from talk2escape.navigation.geodesic import DEFAULT_ROBOT_RADIUS, GeodesicMap, OccupancyGrid
from talk2escape.sim.worlds.base import Pose2D
from talk2escape.sim.worlds.layout import (
    MIN_DOOR_WIDTH,
    WALL_THICKNESS,
    Door,
    Furniture,
    Layout,
    Prim,
    Room,
    Wall,
    build_spec_into,
    rotate_local,
)
from talk2escape.sim.worlds.occupancy import DEFAULT_RESOLUTION, geodesic_map, rasterize

HALF_PI = math.pi / 2


# ---- object templates (group frame: x forward, away from the wall; y to the object's left) -------------

@dataclass
class _Part:
    shape: str
    pos: tuple[float, float, float]
    size: tuple[float, ...]
    colour: str
    material: str
    part: str
    yaw: float = 0.0


@dataclass
class _Obj:
    label: str
    colour: str
    material: str
    x: float
    y: float
    yaw: float
    hx: float
    hy: float
    height: float
    parts: list[_Part]
    blocks: bool = True


Group = list[_Obj]


def _box(part: str, x: float, y: float, z: float, hx: float, hy: float, hz: float, colour: str, material: str) -> _Part:
    return _Part("box", (x, y, z), (hx, hy, hz), colour, material, part)


def _cyl(part: str, x: float, y: float, z: float, r: float, hz: float, colour: str, material: str) -> _Part:
    return _Part("cylinder", (x, y, z), (r, hz), colour, material, part)


def _sph(part: str, x: float, y: float, z: float, r: float, colour: str, material: str) -> _Part:
    return _Part("sphere", (x, y, z), (r,), colour, material, part)


def t_bed(rng: random.Random, colour: str, frame: str, lamp: str, double: bool) -> Group:
    hy = 0.75 if double else 0.48
    bed = _Obj("bed", colour, "fabric", 0.0, 0.0, 0.0, 1.0, hy, 1.1, [
        _box("frame", 0.0, 0.0, 0.15, 1.0, hy, 0.15, frame, "wood"),
        _box("mattress", 0.02, 0.0, 0.37, 0.96, hy - 0.03, 0.07, colour, "fabric"),
        _box("headboard", -0.97, 0.0, 0.55, 0.03, hy, 0.55, frame, "wood"),
        _box("pillow", -0.74, 0.0, 0.5, 0.14, hy - 0.2, 0.06, "white", "fabric"),
    ])
    side = 1 if rng.random() < 0.5 else -1
    ny = side * (hy + 0.27)
    stand = _Obj("nightstand", frame, "wood", -0.76, ny, 0.0, 0.22, 0.22, 0.5,
                 [_box("body", 0.0, 0.0, 0.25, 0.22, 0.22, 0.25, frame, "wood")])
    lamp_o = _Obj("lamp", lamp, "metal", -0.76, ny, 0.0, 0.13, 0.13, 1.0, [
        _cyl("base", 0.0, 0.0, 0.52, 0.07, 0.02, lamp, "metal"),
        _cyl("stem", 0.0, 0.0, 0.68, 0.015, 0.15, lamp, "metal"),
        _cyl("shade", 0.0, 0.0, 0.9, 0.14, 0.1, "warm white", "emissive"),
    ], blocks=False)  # sits on the nightstand, which blocks
    return [bed, stand, lamp_o]


def t_wardrobe(rng: random.Random, colour: str) -> Group:
    hy = rng.choice([0.5, 0.6, 0.7])
    return [_Obj("wardrobe", colour, "wood", 0.0, 0.0, 0.0, 0.3, hy, 2.0, [
        _box("body", 0.0, 0.0, 1.0, 0.3, hy, 1.0, colour, "wood"),
        _box("handle_l", 0.31, 0.06, 1.05, 0.015, 0.015, 0.15, "silver", "metal"),
        _box("handle_r", 0.31, -0.06, 1.05, 0.015, 0.015, 0.15, "silver", "metal"),
    ])]


def t_rug(rng: random.Random, colour: str, hx: float, hy: float) -> Group:
    return [_Obj("rug", colour, "fabric", 0.0, 0.0, 0.0, hx, hy, 0.01,
                 [_box("rug", 0.0, 0.0, 0.006, hx, hy, 0.004, colour, "fabric")], blocks=False)]


def t_plant(rng: random.Random, pot: str) -> Group:
    big = rng.random() < 0.5
    r = 0.3 if big else 0.24
    return [_Obj("plant", pot, "ceramic", 0.0, 0.0, 0.0, r, r, 1.1 if big else 0.8, [
        _cyl("pot", 0.0, 0.0, 0.17, 0.16, 0.17, pot, "ceramic"),
        _sph("leaves", 0.0, 0.0, 0.62 if big else 0.52, r, "leaf green", "foliage"),
        _sph("top", 0.05, 0.03, 0.95 if big else 0.75, r * 0.6, "green", "foliage"),
    ])]


def t_floor_lamp(rng: random.Random, colour: str) -> Group:
    return [_Obj("lamp", colour, "metal", 0.0, 0.0, 0.0, 0.2, 0.2, 1.65, [
        _cyl("base", 0.0, 0.0, 0.015, 0.16, 0.015, colour, "metal"),
        _cyl("pole", 0.0, 0.0, 0.75, 0.015, 0.72, colour, "metal"),
        _cyl("shade", 0.0, 0.0, 1.52, 0.2, 0.13, "warm white", "emissive"),
    ])]


def t_sofa(rng: random.Random, colour: str) -> Group:
    hy = rng.choice([0.9, 1.0, 1.1])
    return [_Obj("sofa", colour, "fabric", 0.0, 0.0, 0.0, 0.45, hy, 0.85, [
        _box("seat", 0.05, 0.0, 0.22, 0.4, hy - 0.12, 0.2, colour, "fabric"),
        _box("back", -0.35, 0.0, 0.45, 0.1, hy, 0.4, colour, "fabric"),
        _box("arm_l", 0.0, hy - 0.06, 0.3, 0.45, 0.06, 0.3, colour, "fabric"),
        _box("arm_r", 0.0, -hy + 0.06, 0.3, 0.45, 0.06, 0.3, colour, "fabric"),
    ])]


def t_tv(rng: random.Random, cabinet: str) -> Group:
    return [
        _Obj("cabinet", cabinet, "wood", 0.0, 0.0, 0.0, 0.22, 0.75, 0.5,
             [_box("body", 0.0, 0.0, 0.25, 0.22, 0.75, 0.25, cabinet, "wood")]),
        _Obj("tv", "black", "plastic", -0.05, 0.0, 0.0, 0.1, 0.6, 1.25, [
            _box("stand", -0.05, 0.0, 0.54, 0.08, 0.15, 0.04, "black", "plastic"),
            _box("screen", -0.05, 0.0, 0.93, 0.03, 0.6, 0.34, "black", "glass"),
        ], blocks=False),  # on the cabinet
    ]


def t_table(rng: random.Random, colour: str, hx: float, hy: float, h: float, chairs: int, chair_colour: str) -> Group:
    lx, ly = hx - 0.06, hy - 0.06
    table = _Obj("table", colour, "wood", 0.0, 0.0, 0.0, hx, hy, h, [
        _box("top", 0.0, 0.0, h - 0.02, hx, hy, 0.02, colour, "wood"),
        *[_cyl(f"leg{i}", sx * lx, sy * ly, (h - 0.04) / 2, 0.03, (h - 0.04) / 2, colour, "wood")
          for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1)))],
    ])
    group = [table]
    spots = [(0.0, hy + 0.3, -HALF_PI), (0.0, -hy - 0.3, HALF_PI), (hx + 0.3, 0.0, math.pi), (-hx - 0.3, 0.0, 0.0)]
    for (cx, cy, cyaw) in spots[:chairs]:
        group.append(_chair(chair_colour, cx, cy, cyaw))
    return group


def _chair(colour: str, x: float, y: float, yaw: float, office: bool = False) -> _Obj:
    # chair frame: forward = the way a sitter faces; the back is at -x
    return _Obj("chair", colour, "plastic" if office else "wood", x, y, yaw, 0.22, 0.22, 0.9, [
        _box("seat", 0.0, 0.0, 0.45, 0.21, 0.21, 0.025, colour, "fabric" if office else "wood"),
        _box("back", -0.19, 0.0, 0.7, 0.02, 0.2, 0.22, colour, "fabric" if office else "wood"),
        _cyl("post", 0.0, 0.0, 0.22, 0.03, 0.21, "black" if office else colour, "metal" if office else "wood"),
    ])


def t_bookshelf(rng: random.Random, colour: str) -> Group:
    hy = rng.choice([0.45, 0.55, 0.65])
    book_colours = ["red", "blue", "green", "yellow", "orange", "purple", "teal"]
    parts = [_box("frame", 0.0, 0.0, 0.9, 0.18, hy, 0.9, colour, "wood")]
    for i, z in enumerate((0.35, 0.8, 1.25, 1.65)[: rng.choice([3, 4])]):
        parts.append(_box(f"books{i}", 0.17, 0.0, z, 0.015, hy - 0.05, 0.15, rng.choice(book_colours), "paint"))
    return [_Obj("bookshelf", colour, "wood", 0.0, 0.0, 0.0, 0.18, hy, 1.8, parts)]


def t_counter(rng: random.Random, colour: str, top: str) -> Group:
    hy = rng.choice([0.8, 0.95, 1.1])
    counter = _Obj("counter", colour, "wood", 0.0, 0.0, 0.0, 0.3, hy, 0.92, [
        _box("body", 0.0, 0.0, 0.44, 0.3, hy, 0.44, colour, "wood"),
        _box("top", 0.0, 0.0, 0.9, 0.31, hy + 0.01, 0.02, top, "stone"),
    ])
    sy = rng.uniform(-hy + 0.35, hy - 0.35)
    sink = _Obj("sink", "silver", "metal", 0.0, sy, 0.0, 0.22, 0.28, 1.1, [
        _box("basin", 0.02, 0.0, 0.925, 0.2, 0.26, 0.01, "silver", "metal"),
        _cyl("tap", -0.2, 0.0, 1.0, 0.02, 0.08, "silver", "metal"),
    ], blocks=False)
    stove_y = -hy + 0.3 if sy > 0 else hy - 0.3
    stove = _Obj("stove", "black", "glass", 0.0, stove_y, 0.0, 0.25, 0.28, 0.93,
                 [_box("hob", 0.0, 0.0, 0.925, 0.25, 0.28, 0.008, "black", "glass")], blocks=False)
    return [counter, sink, stove]


def t_fridge(rng: random.Random, colour: str) -> Group:
    return [_Obj("fridge", colour, "metal", 0.0, 0.0, 0.0, 0.35, 0.35, 1.85, [
        _box("body", 0.0, 0.0, 0.925, 0.35, 0.35, 0.925, colour, "metal"),
        _box("handle", 0.36, 0.25, 1.1, 0.015, 0.015, 0.3, "silver" if colour != "silver" else "black", "metal"),
    ])]


def t_toilet(rng: random.Random, colour: str) -> Group:
    return [_Obj("toilet", colour, "ceramic", 0.0, 0.0, 0.0, 0.36, 0.22, 0.8, [
        _cyl("bowl", 0.07, 0.0, 0.2, 0.19, 0.2, colour, "ceramic"),
        _box("tank", -0.26, 0.0, 0.55, 0.1, 0.21, 0.22, colour, "ceramic"),
    ])]


def t_basin(rng: random.Random, colour: str) -> Group:
    return [
        _Obj("sink", colour, "ceramic", 0.0, 0.0, 0.0, 0.25, 0.3, 0.92, [
            _cyl("pedestal", 0.0, 0.0, 0.4, 0.08, 0.4, colour, "ceramic"),
            _box("basin", 0.0, 0.0, 0.85, 0.24, 0.29, 0.07, colour, "ceramic"),
        ]),
        _Obj("mirror", "silver", "glass", -0.24, 0.0, 0.0, 0.01, 0.3, 1.8,
             [_box("glass", 0.0, 0.0, 1.45, 0.01, 0.3, 0.35, "silver", "glass")], blocks=False),
    ]


def t_bathtub(rng: random.Random, colour: str) -> Group:
    return [_Obj("bathtub", colour, "ceramic", 0.0, 0.0, 0.0, 0.38, 0.8, 0.55, [
        _box("shell", 0.0, 0.0, 0.27, 0.38, 0.8, 0.27, colour, "ceramic"),
        _box("water", 0.0, 0.0, 0.545, 0.3, 0.72, 0.005, "teal", "glass"),
    ])]


def t_desk(rng: random.Random, colour: str, chair: str) -> Group:
    hy = rng.choice([0.6, 0.7, 0.8])
    desk = _Obj("desk", colour, "wood", 0.0, 0.0, 0.0, 0.35, hy, 0.75, [
        _box("top", 0.0, 0.0, 0.73, 0.35, hy, 0.02, colour, "wood"),
        _box("side_l", 0.0, hy - 0.02, 0.355, 0.33, 0.02, 0.355, colour, "wood"),
        _box("side_r", 0.0, -hy + 0.02, 0.355, 0.33, 0.02, 0.355, colour, "wood"),
    ])
    monitor = _Obj("monitor", "black", "plastic", -0.2, 0.0, 0.0, 0.05, 0.3, 1.15,
                   [_box("screen", 0.0, 0.0, 0.97, 0.02, 0.3, 0.2, "black", "glass")], blocks=False)
    return [desk, monitor, _chair(chair, 0.6, 0.0, math.pi, office=True)]


def t_painting(rng: random.Random, colour: str, hy: float) -> Group:
    return [_Obj("painting", colour, "paint", 0.0, 0.0, 0.0, 0.02, hy, 1.9, [
        _box("frame", 0.0, 0.0, 1.5, 0.015, hy, 0.3, "black", "wood"),
        _box("canvas", 0.017, 0.0, 1.5, 0.003, hy - 0.04, 0.26, colour, "paint"),
    ], blocks=False)]


# ---- placement ----------------------------------------------------------------------------------------

def _group_bounds(group: Group, yaw: float) -> tuple[float, float, float, float]:
    """World-frame (xmin, xmax, ymin, ymax) of the blocking+visual footprints of a group at the origin."""
    xs, ys = [], []
    for o in group:
        ox, oy = rotate_local(o.x, o.y, yaw)
        oyaw = yaw + o.yaw
        c, s = abs(math.cos(oyaw)), abs(math.sin(oyaw))
        ex, ey = c * o.hx + s * o.hy, s * o.hx + c * o.hy
        xs += [ox - ex, ox + ex]
        ys += [oy - ey, oy + ey]
    return min(xs), max(xs), min(ys), max(ys)


def _snap(a: float) -> float:
    k = int(round(a / HALF_PI)) % 4
    return [0.0, HALF_PI, math.pi, -HALF_PI][k]


def _to_furniture(group: Group, gx: float, gy: float, gyaw: float, room: str, uid0: int) -> list[Furniture]:
    out = []
    for i, o in enumerate(group):
        dx, dy = rotate_local(o.x, o.y, gyaw)
        x, y = gx + dx, gy + dy
        yaw = _snap(gyaw + o.yaw)
        parts = []
        for p in o.parts:
            px, py = rotate_local(p.pos[0], p.pos[1], yaw)
            parts.append(Prim(p.shape, (_r(x + px), _r(y + py), _r(p.pos[2])), tuple(_r(s) for s in p.size),
                              p.colour, p.material, _snap(yaw + p.yaw) if p.shape == "box" else 0.0, p.part))
        out.append(Furniture(uid0 + i, o.label, o.colour, o.material, room, _r(x), _r(y), yaw, o.hx, o.hy,
                             o.height, o.blocks, tuple(parts)))
    return out


def _r(v: float) -> float:
    return float(round(v, 4)) + 0.0


Rect = tuple[float, float, float, float]


def _overlap(a: Rect, b: Rect, margin: float = 0.0) -> bool:
    return a[0] < b[1] + margin and b[0] < a[1] + margin and a[2] < b[3] + margin and b[2] < a[3] + margin


WALLS = ("S", "N", "W", "E")
_WALL_YAW = {"S": HALF_PI, "N": -HALF_PI, "W": 0.0, "E": math.pi}


@dataclass
class _RoomPlacer:
    room: Room
    doors: list[Door]
    rng: random.Random
    placed: list[Furniture] = field(default_factory=list)
    rects: list[Rect] = field(default_factory=list)  # footprints of blocking groups
    next_uid: int = 0
    res: float = 0.1

    @property
    def interior(self) -> Rect:
        t = WALL_THICKNESS / 2
        return self.room.x0 + t, self.room.x1 - t, self.room.y0 + t, self.room.y1 - t

    def keepouts(self, depth: float = 1.0) -> list[Rect]:
        ix0, ix1, iy0, iy1 = self.interior
        out = []
        for d in self.doors:
            a0, a1 = d.center - d.width / 2 - 0.3, d.center + d.width / 2 + 0.3
            if d.axis == "x":
                out.append((a0, a1, d.line - depth, d.line + depth))
            else:
                out.append((d.line - depth, d.line + depth, a0, a1))
        return out

    def _pose(self, group: Group, mode: str, wall: str | None) -> tuple[float, float, float]:
        ix0, ix1, iy0, iy1 = self.interior
        gap = 0.02
        if mode == "centre":
            yaw = self.rng.choice([0.0, HALF_PI])
            bx0, bx1, by0, by1 = _group_bounds(group, yaw)
            m = 0.45
            lo_x, hi_x = ix0 + m - bx0, ix1 - m - bx1
            lo_y, hi_y = iy0 + m - by0, iy1 - m - by1
            if lo_x > hi_x or lo_y > hi_y:
                raise _NoFit
            return self.rng.uniform(lo_x, hi_x), self.rng.uniform(lo_y, hi_y), yaw
        wall = wall or self.rng.choice(WALLS)
        yaw = _WALL_YAW[wall]
        bx0, bx1, by0, by1 = _group_bounds(group, yaw)
        if wall in ("S", "N"):
            lo, hi = ix0 - bx0, ix1 - bx1
            if lo > hi:
                raise _NoFit
            along = (lo if self.rng.random() < 0.5 else hi) if mode == "corner" else self.rng.uniform(lo, hi)
            y = iy0 + gap - by0 if wall == "S" else iy1 - gap - by1
            return along, y, yaw
        lo, hi = iy0 - by0, iy1 - by1
        if lo > hi:
            raise _NoFit
        along = (lo if self.rng.random() < 0.5 else hi) if mode == "corner" else self.rng.uniform(lo, hi)
        x = ix0 + gap - bx0 if wall == "W" else ix1 - gap - bx1
        return x, along, yaw

    def place(self, group: Group, mode: str = "wall", walls: tuple[str, ...] | None = None,
              tries: int = 30, keepout: bool = True) -> list[Furniture] | None:
        blocking = any(o.blocks for o in group)
        for _ in range(tries):
            wall = self.rng.choice(walls) if walls else None
            try:
                x, y, yaw = self._pose(group, mode, wall)
            except _NoFit:
                continue
            b = _group_bounds(group, yaw)
            rect = (b[0] + x, b[1] + x, b[2] + y, b[3] + y)
            if blocking or keepout:
                if keepout and any(_overlap(rect, k) for k in self.keepouts()):
                    continue
                if blocking and any(_overlap(rect, r, 0.05) for r in self.rects):
                    continue
            objs = _to_furniture(group, x, y, yaw, self.room.id, self.next_uid)
            if blocking and not self._connected(self.placed + objs):
                continue
            self.placed += objs
            if blocking:
                self.rects.append(rect)
            self.next_uid += len(objs)
            return objs
        return None

    def _connected(self, objs: list[Furniture]) -> bool:
        """The room's free space (for an inflated robot) is one piece that reaches every door and lets
        the robot get within 0.8 m of every blocking object."""
        ix0, ix1, iy0, iy1 = self.interior
        res = self.res
        w = int(math.ceil((ix1 - ix0) / res))
        h = int(math.ceil((iy1 - iy0) / res))
        xs = ix0 + (np.arange(w) + 0.5) * res
        ys = iy0 + (np.arange(h) + 0.5) * res
        occ = np.zeros((h, w), dtype=bool)
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True  # walls
        # door openings stay free at the border
        for d in self.doors:
            a = (xs if d.axis == "x" else ys)
            sel = np.abs(a - d.center) < d.width / 2
            if d.axis == "x":
                row = 0 if abs(d.line - self.room.y0) < abs(d.line - self.room.y1) else h - 1
                occ[row, sel] = False
            else:
                col = 0 if abs(d.line - self.room.x0) < abs(d.line - self.room.x1) else w - 1
                occ[sel, col] = False
        for f in objs:
            if not f.blocks:
                continue
            x0, x1, y0, y1 = f.footprint_world
            occ |= ((xs[None, :] > x0 - res / 2) & (xs[None, :] < x1 + res / 2)
                    & (ys[:, None] > y0 - res / 2) & (ys[:, None] < y1 + res / 2))
        free = ndimage.distance_transform_edt(~occ) * res > DEFAULT_ROBOT_RADIUS + 0.05
        lab, n = ndimage.label(free, structure=np.ones((3, 3)))
        if n == 0:
            return False
        sizes = np.bincount(lab.ravel())[1:]
        main = int(np.argmax(sizes)) + 1
        if sizes.sum() - sizes[main - 1] > 0.05 * sizes.sum():
            return False
        mask = lab == main
        for d in self.doors:  # the cells just inside each door
            px, py = d.position
            px = min(max(px, ix0 + 0.45), ix1 - 0.45)
            py = min(max(py, iy0 + 0.45), iy1 - 0.45)
            c, r = int((px - ix0) / res), int((py - iy0) / res)
            win = mask[max(0, r - 2):r + 3, max(0, c - 2):c + 3]
            if not win.any():
                return False
        for f in objs:
            if not f.blocks:
                continue
            x0, x1, y0, y1 = f.footprint_world
            dx = np.maximum(np.maximum(x0 - xs, xs - x1), 0.0)
            dy = np.maximum(np.maximum(y0 - ys, ys - y1), 0.0)
            near = (dy[:, None] ** 2 + dx[None, :] ** 2) < 0.8 ** 2
            if not (near & mask).any():
                return False
        return True


class _NoFit(Exception):
    pass


# ---- the house plan -------------------------------------------------------------------------------------

SOFA = ["red", "blue", "green", "gray", "beige", "teal", "orange", "purple"]
BED = ["blue", "red", "green", "yellow", "purple", "pink", "teal", "orange"]
WOODS = ["light wood", "dark wood", "white", "black"]
POTS = ["terracotta", "white", "gray", "black"]
RUGS = ["red", "blue", "beige", "gray", "green", "teal"]
ART = ["blue", "orange", "yellow", "red", "green", "purple"]
DOOR_FRAMES = ["white", "dark wood", "gray", "light wood"]
FLOORS = {
    "living room": [("light wood", "wood"), ("dark wood", "wood")],
    "bedroom": [("beige", "fabric"), ("light wood", "wood")],
    "kitchen": [("gray", "stone"), ("white", "ceramic")],
    "bathroom": [("gray", "ceramic"), ("teal", "ceramic")],
    "office": [("dark wood", "wood"), ("beige", "fabric")],
    "hallway": [("light wood", "wood"), ("dark wood", "wood")],
}


def _q(v: float, step: float = 0.05) -> float:
    return _r(round(v / step) * step)


@lru_cache(maxsize=32)
def generate_layout(seed: int) -> Layout:
    """The house for ``seed`` (deterministic: same seed, same layout, same MjSpec bytes)."""
    rng = random.Random(f"talk2escape-house-{seed}")
    aliased = rng.random() < 0.6
    hall_w = _q(rng.uniform(1.6, 2.0))
    n_south, n_north = rng.choice([(2, 2), (2, 3), (3, 2)])
    d_s, d_n = _q(rng.uniform(3.6, 4.6)), _q(rng.uniform(3.6, 4.6))
    living_w = _q(rng.uniform(4.6, 6.0))

    kinds = ["kitchen", "bedroom", "bedroom", "bathroom", "office"]
    if n_south + n_north == 4:
        kinds.remove(rng.choice(["office", "bathroom"]))
    # side lists, west -> east; the kitchen goes next to the living room
    south: list[str] = []
    north: list[str] = []
    rest = [k for k in kinds if k != "kitchen"]
    kitchen_side = rng.choice(["S", "N"])
    (south if kitchen_side == "S" else north).append("kitchen")
    alias_side = None
    if aliased:
        # two bedrooms next to each other on one side with room for both
        cands = [s for s, lst, n in (("S", south, n_south), ("N", north, n_north)) if n - len(lst) >= 2]
        alias_side = rng.choice(cands)
        rest.remove("bedroom")
        rest.remove("bedroom")
    rng.shuffle(rest)
    for side, lst, n in (("S", south, n_south), ("N", north, n_north)):
        if side == alias_side:
            pos = rng.randrange(0, n - len(lst) - 1)  # index among the free slots for the pair
            free = n - len(lst)
            slots = [None] * free
            slots[pos] = slots[pos + 1] = "bedroom"
            for i in range(free):
                if slots[i] is None:
                    slots[i] = rest.pop()
            lst += slots
        else:
            while len(lst) < n:
                lst.append(rest.pop())

    def widths(n: int) -> list[float]:
        return [_q(rng.uniform(3.0, 4.4)) for _ in range(n)]

    ws, wn = widths(n_south), widths(n_north)
    if alias_side:
        lst, w = (south, ws) if alias_side == "S" else (north, wn)
        i = lst.index("bedroom")
        w[i + 1] = w[i]  # identical twins
    hall_len = max(sum(ws), sum(wn))
    # stretch the last non-twin room of the shorter side so both sides end together
    for side, lst, w in (("S", south, ws), ("N", north, wn)):
        short = hall_len - sum(w)
        if short > 1e-6:
            free = [k for k in range(len(w)) if not (side == alias_side and lst[k] == "bedroom")]
            if free:
                w[free[-1]] = _r(w[free[-1]] + short)
            else:  # only the twins on this side: widen both alike
                w[:] = [_r(v + short / len(w)) for v in w]

    width = _r(living_w + hall_len)
    depth = _r(d_s + hall_w + d_n)
    hy0, hy1 = d_s, _r(d_s + hall_w)

    rooms: list[Room] = []
    counters: dict[str, int] = {}

    def add_room(kind: str, x0: float, y0: float, x1: float, y1: float, floor=None) -> Room:
        counters[kind] = counters.get(kind, 0) + 1
        fc, fm = floor or rng.choice(FLOORS[kind])
        r = Room(f"{kind.replace(' ', '_')}_{counters[kind]}", kind, _r(x0), _r(y0), _r(x1), _r(y1), fc, fm)
        rooms.append(r)
        return r

    living = add_room("living room", 0.0, 0.0, living_w, depth)
    hall = add_room("hallway", living_w, hy0, width, hy1)
    bedroom_floor = rng.choice(FLOORS["bedroom"])
    side_rooms: list[tuple[Room, str]] = []
    for side, lst, w in (("S", south, ws), ("N", north, wn)):
        x = living_w
        for kind, wi in zip(lst, w):
            y0, y1 = (0.0, hy0) if side == "S" else (hy1, depth)
            side_rooms.append((add_room(kind, x, y0, x + wi, y1, bedroom_floor if kind == "bedroom" else None), side))
            x = _r(x + wi)

    # ---- doors -----------------------------------------------------------------------------------------
    doors: list[Door] = []

    def add_door(axis, line, center, width_, a, b, colour) -> Door:
        d = Door(len(doors), axis, _r(line), _r(center), _r(max(width_, MIN_DOOR_WIDTH)), (a, b), colour)
        doors.append(d)
        return d

    add_door("y", living_w, (hy0 + hy1) / 2, hall_w - 0.2, living.id, hall.id, rng.choice(DOOR_FRAMES))
    twin_ids: list[str] = []
    twin_offset = twin_width = twin_colour = None
    for room, side in side_rooms:
        line = hy0 if side == "S" else hy1
        is_twin = bool(alias_side) and room.kind == "bedroom" and side == alias_side
        if is_twin and twin_offset is not None:
            off, dw, colour = twin_offset, twin_width, twin_colour
        else:
            dw = _q(rng.uniform(0.9, 1.1))
            off = _q(rng.uniform(0.45 + dw / 2, (room.x1 - room.x0) - 0.45 - dw / 2))
            colour = rng.choice(DOOR_FRAMES)
        if is_twin:
            twin_ids.append(room.id)
            twin_offset, twin_width, twin_colour = off, dw, colour
        add_door("x", line, room.x0 + off, dw, room.id, hall.id, colour)
        if room.kind == "kitchen" and abs(room.x0 - living_w) < 1e-6:
            y_lo, y_hi = room.y0, room.y1
            kw = _q(rng.uniform(1.0, 1.2))
            c = _q(rng.uniform(y_lo + 0.5 + kw / 2, y_hi - 0.5 - kw / 2))
            add_door("y", living_w, c, kw, living.id, room.id, rng.choice(DOOR_FRAMES))

    # ---- walls (cut at doors) ----------------------------------------------------------------------------
    t = WALL_THICKNESS
    lines: list[tuple[str, float, float, float]] = [  # (axis, line, from, to)
        ("x", 0.0, -t / 2, width + t / 2), ("x", depth, -t / 2, width + t / 2),
        ("y", 0.0, 0.0, depth), ("y", width, 0.0, depth),
        ("x", hy0, living_w, width), ("x", hy1, living_w, width),
        ("y", living_w, 0.0, depth),
    ]
    for room, side in side_rooms:
        if room.x1 < width - 1e-6:
            lines.append(("y", room.x1, room.y0, room.y1))
    walls: list[Wall] = []
    for axis, line, a0, a1 in lines:
        cuts = sorted((d.center - d.width / 2 - 0.05, d.center + d.width / 2 + 0.05)
                      for d in doors if d.axis == axis and abs(d.line - line) < 1e-6 and a0 < d.center < a1)
        pos = a0
        for c0, c1 in cuts + [(a1, a1)]:
            if c0 - pos > 1e-3:
                if axis == "x":
                    walls.append(Wall(_r(pos), _r(line), _r(c0), _r(line)))
                else:
                    walls.append(Wall(_r(line), _r(pos), _r(line), _r(c0)))
            pos = max(pos, c1)

    # ---- furniture ---------------------------------------------------------------------------------------
    furniture: list[Furniture] = []
    uid = 0

    def placer(room: Room) -> _RoomPlacer:
        return _RoomPlacer(room, [d for d in doors if room.id in d.rooms], rng, next_uid=uid)

    twin_template: list[Furniture] | None = None
    for room in rooms:
        if room.id in twin_ids[1:] and twin_template is not None:
            src = rooms[[r.id for r in rooms].index(twin_ids[0])]
            dx, dy = room.x0 - src.x0, room.y0 - src.y0
            objs = [_translate(f, dx, dy, room.id, uid + i) for i, f in enumerate(twin_template)]
        else:
            p = placer(room)
            _furnish(room, p, rng, living_w=living_w)
            objs = p.placed
            if room.id == (twin_ids[0] if twin_ids else None):
                twin_template = objs
        furniture += objs
        uid += len(objs)

    lights = []
    for r in rooms:
        cx, cy = r.centre
        if r.kind in ("living room", "hallway") and max(r.x1 - r.x0, r.y1 - r.y0) > 7:
            if r.x1 - r.x0 > r.y1 - r.y0:
                lights += [(_r((r.x0 * 3 + r.x1) / 4), _r(cy), 2.4), (_r((r.x0 + 3 * r.x1) / 4), _r(cy), 2.4)]
            else:
                lights += [(_r(cx), _r((r.y0 * 3 + r.y1) / 4), 2.4), (_r(cx), _r((r.y0 + 3 * r.y1) / 4), 2.4)]
        else:
            lights.append((_r(cx), _r(cy), 2.4))
    lights = lights[:8]  # OpenGL renders at most 8 lights

    layout = Layout(
        name=f"house_s{seed:04d}", seed=seed, width=width, depth=depth, rooms=tuple(rooms), walls=tuple(walls),
        doors=tuple(doors), furniture=tuple(furniture), spawn=(0.0, 0.0, 0.0),
        alias_pair=(twin_ids[0], twin_ids[1]) if len(twin_ids) == 2 else None,
        wall_colour=rng.choice(["white", "beige"]), lights=tuple(lights),
    )
    return replace(layout, spawn=_spawn(layout))


def _translate(f: Furniture, dx: float, dy: float, room: str, uid: int) -> Furniture:
    parts = tuple(replace(p, pos=(_r(p.pos[0] + dx), _r(p.pos[1] + dy), p.pos[2])) for p in f.parts)
    return replace(f, uid=uid, room=room, x=_r(f.x + dx), y=_r(f.y + dy), parts=parts)


def _opposite(w: str) -> str:
    return {"S": "N", "N": "S", "W": "E", "E": "W"}[w]


def _wall_of(f: Furniture) -> str:
    return {HALF_PI: "S", -HALF_PI: "N", 0.0: "W", math.pi: "E"}.get(f.yaw, "S")


def _furnish(room: Room, p: _RoomPlacer, rng: random.Random, living_w: float) -> None:
    kind = room.kind
    area = (room.x1 - room.x0) * (room.y1 - room.y0)
    if kind == "living room":
        sofa = p.place(t_sofa(rng, rng.choice(SOFA)), "wall", ("W",) if rng.random() < 0.6 else None)
        if sofa:
            opp = _opposite(_wall_of(sofa[0]))
            p.place(t_tv(rng, rng.choice(WOODS)), "wall", (opp,))
            s = sofa[0]
            fx, fy = s.forward
            # coffee table and rug in front of the sofa
            table = t_table(rng, rng.choice(WOODS), 0.3, 0.55, 0.42, 0, "black")
            for d in (1.3, 1.5, 1.7):
                cx, cy = s.x + fx * d, s.y + fy * d
                yaw = s.yaw
                objs = _to_furniture(table, cx, cy, yaw, room.id, p.next_uid)
                fp = objs[0].footprint_world
                if not any(_overlap(fp, k) for k in p.keepouts()) and all(not _overlap(fp, r, 0.05) for r in p.rects) \
                        and p._connected(p.placed + objs):
                    p.placed += objs
                    p.rects.append(fp)
                    p.next_uid += 1
                    rug = _to_furniture(t_rug(rng, rng.choice(RUGS), 0.8, 1.2), cx, cy, yaw, room.id, p.next_uid)
                    p.placed += rug
                    p.next_uid += 1
                    break
        p.place(t_bookshelf(rng, rng.choice(WOODS)), "wall")
        p.place(t_plant(rng, rng.choice(POTS)), "corner")
        p.place(t_floor_lamp(rng, rng.choice(["black", "silver", "white"])), "corner")
        if area > 24:
            n_chairs = rng.choice([2, 4])
            p.place(t_table(rng, rng.choice(WOODS), 0.45, 0.7, 0.75, n_chairs, rng.choice(WOODS)), "centre")
        p.place(t_painting(rng, rng.choice(ART), 0.45), "wall", keepout=True)
    elif kind == "kitchen":
        counter = p.place(t_counter(rng, rng.choice(["white", "gray", "light wood", "dark wood"]),
                                    rng.choice(["black", "gray", "white"])), "wall")
        walls = tuple(w for w in WALLS if not counter or w != _wall_of(counter[0]))
        p.place(t_fridge(rng, rng.choice(["white", "silver", "black"])), "corner", walls)
        if area > 13:
            p.place(t_table(rng, rng.choice(WOODS), 0.4, 0.4, 0.75, 2, rng.choice(WOODS)), "centre")
        p.place(t_plant(rng, rng.choice(POTS)), "corner")
    elif kind == "bedroom":
        bed = p.place(t_bed(rng, rng.choice(BED), rng.choice(["light wood", "dark wood", "white"]),
                            rng.choice(["black", "silver", "white"]), double=area > 12), "wall")
        if bed:
            b = bed[0]
            fx, fy = b.forward
            rug = _to_furniture(t_rug(rng, rng.choice(RUGS), 0.4, 0.9), b.x + fx * 1.45, b.y + fy * 1.45, b.yaw,
                                room.id, p.next_uid)
            if all(not _overlap(rug[0].footprint_world, r) for r in p.rects):
                p.placed += rug
                p.next_uid += 1
        p.place(t_wardrobe(rng, rng.choice(["white", "light wood", "dark wood", "gray"])), "wall")
        if rng.random() < 0.6:
            p.place(t_plant(rng, rng.choice(POTS)), "corner")
    elif kind == "bathroom":
        p.place(t_toilet(rng, rng.choice(["white", "white", "gray"])), "wall")
        p.place(t_basin(rng, "white"), "wall")
        p.place(t_bathtub(rng, rng.choice(["white", "beige"])), "corner")
    elif kind == "office":
        p.place(t_desk(rng, rng.choice(WOODS), rng.choice(["black", "gray", "blue", "red"])), "wall")
        p.place(t_bookshelf(rng, rng.choice(WOODS)), "wall")
        p.place(t_plant(rng, rng.choice(POTS)), "corner")
        p.place(t_floor_lamp(rng, rng.choice(["black", "silver"])), "corner")
    elif kind == "hallway":
        # a plant at the far (east) end and a painting or two on the long walls
        p.place(t_plant(rng, rng.choice(POTS)), "corner", ("E",))
        for _ in range(2):
            p.place(t_painting(rng, rng.choice(ART), 0.35), "wall", ("S", "N"), keepout=True)


def _spawn(layout: Layout) -> tuple[float, float, float]:
    """A free cell near the living room centre, facing the hallway (+x)."""
    gm = geodesic_map(layout)
    living = layout.rooms[0]
    cx, cy = living.centre
    free = np.argwhere(gm.grid.free)
    pts = gm.grid.cell_to_world(free)
    inside = (pts[:, 0] > living.x0) & (pts[:, 0] < living.x1) & (pts[:, 1] > living.y0) & (pts[:, 1] < living.y1)
    pts = pts[inside]
    best = pts[int(np.argmin(np.sum((pts - [cx, cy]) ** 2, axis=1)))]
    return _r(best[0]), _r(best[1]), 0.0


# ---- the world ----------------------------------------------------------------------------------------

@dataclass
class HouseWorld:
    """A procedural house (``WorldConfig(name="house", seed=N)``)."""

    seed: int = 0
    name: str = "house"

    @cached_property
    def layout(self) -> Layout:
        return generate_layout(self.seed)

    @property
    def spawn(self) -> Pose2D:
        x, y, yaw = self.layout.spawn
        return Pose2D(x, y, yaw)

    def add_to(self, spec: mujoco.MjSpec) -> None:
        build_spec_into(self.layout, spec)

    def occupancy(self, resolution: float = DEFAULT_RESOLUTION) -> OccupancyGrid:
        """Ground-truth occupancy grid (not inflated)."""
        return rasterize(self.layout, resolution)

    def geodesic(self, resolution: float = DEFAULT_RESOLUTION, radius: float = DEFAULT_ROBOT_RADIUS) -> GeodesicMap:
        """Geodesic map on the grid inflated by the robot radius (cached)."""
        return geodesic_map(self.layout, resolution, radius)


def house_spec(seed: int) -> mujoco.MjSpec:
    """An MjSpec holding just the house (no robot): handy for tests and top-down renders."""
    spec = mujoco.MjSpec()
    HouseWorld(seed).add_to(spec)
    return spec

