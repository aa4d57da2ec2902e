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

from talk2escape.sim.worlds.furniture import (
    Group, t_basin, t_bathtub, t_bed, t_bookshelf, t_counter, t_desk, t_floor_lamp, t_fridge, t_painting, t_plant, t_rug,
    t_sofa, t_table, t_toilet, t_tv, t_wardrobe,
)

HALF_PI = math.pi / 2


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
