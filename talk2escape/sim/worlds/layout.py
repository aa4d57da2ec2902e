"""A floor plan as plain data: rooms, wall segments, doorways and furniture made of primitives.

The same :class:`Layout` builds the MjSpec (:func:`build_spec_into`) and the ground-truth occupancy
grid (:mod:`talk2escape.sim.worlds.occupancy`), so what the robot bumps into and what the planner avoids
cannot drift apart. All coordinates are MuJoCo world coordinates (metres, z up); the house occupies
``[0, width] x [0, depth]``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Literal

import mujoco

from talk2escape.sim.worlds.base import add_box, add_floor, add_lights
from talk2escape.sim.semantics import geom_name

WALL_HEIGHT = 2.5
WALL_THICKNESS = 0.10
DOOR_HEIGHT = 2.05
MIN_DOOR_WIDTH = 0.8  # clear opening a Go2 can pass (body 0.31 m wide, legs a bit wider)

Shape = Literal["box", "cylinder", "sphere"]

# colour name -> rgba; the names are what instructions say
PALETTE: dict[str, tuple[float, float, float, float]] = {
    "red": (0.75, 0.15, 0.12, 1.0),
    "blue": (0.16, 0.30, 0.75, 1.0),
    "green": (0.20, 0.55, 0.25, 1.0),
    "yellow": (0.92, 0.78, 0.20, 1.0),
    "orange": (0.90, 0.50, 0.15, 1.0),
    "purple": (0.50, 0.25, 0.60, 1.0),
    "pink": (0.90, 0.55, 0.65, 1.0),
    "teal": (0.15, 0.55, 0.55, 1.0),
    "white": (0.93, 0.93, 0.91, 1.0),
    "black": (0.10, 0.10, 0.11, 1.0),
    "gray": (0.50, 0.50, 0.52, 1.0),
    "silver": (0.75, 0.76, 0.78, 1.0),
    "brown": (0.45, 0.30, 0.18, 1.0),
    "beige": (0.85, 0.78, 0.62, 1.0),
    "light wood": (0.74, 0.57, 0.37, 1.0),
    "dark wood": (0.36, 0.23, 0.13, 1.0),
    "terracotta": (0.70, 0.38, 0.24, 1.0),
    "leaf green": (0.16, 0.50, 0.20, 1.0),
    "warm white": (1.00, 0.95, 0.80, 1.0),
}

# material name -> MjsMaterial settings (colour comes from the geom's rgba, which overrides the material's)
MATERIALS: dict[str, dict[str, float]] = {
    "wood": {"specular": 0.2, "shininess": 0.3},
    "fabric": {"specular": 0.05, "shininess": 0.05},
    "leather": {"specular": 0.4, "shininess": 0.5},
    "metal": {"specular": 0.8, "shininess": 0.8},
    "ceramic": {"specular": 0.6, "shininess": 0.7},
    "plastic": {"specular": 0.4, "shininess": 0.4},
    "stone": {"specular": 0.3, "shininess": 0.4},
    "paint": {"specular": 0.1, "shininess": 0.1},
    "foliage": {"specular": 0.1, "shininess": 0.2},
    "glass": {"specular": 0.9, "shininess": 0.9},
    "emissive": {"specular": 0.0, "shininess": 0.0, "emission": 0.8},
}


@dataclass(frozen=True)
class Prim:
    """One MuJoCo primitive in world coordinates.

    ``size``: box half-extents (3); cylinder (radius, half-height); sphere (radius,).
    """

    shape: Shape
    pos: tuple[float, float, float]
    size: tuple[float, ...]
    colour: str
    material: str
    yaw: float = 0.0
    part: str = ""


@dataclass(frozen=True)
class Furniture:
    """A labelled object: its footprint (what blocks the robot) and the primitives that draw it."""

    uid: int
    label: str
    colour: str
    material: str
    room: str
    x: float
    y: float
    yaw: float  # multiples of pi/2 only, so footprints stay axis-aligned
    hx: float  # footprint half-extent along the object's forward axis
    hy: float  # footprint half-extent along its left axis
    height: float
    blocks: bool
    parts: tuple[Prim, ...]

    @property
    def description(self) -> str:
        return f"{self.colour} {LABEL_WORDS.get(self.label, self.label)}"

    @property
    def footprint_world(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the axis-aligned footprint."""
        c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
        ex = c * self.hx + s * self.hy
        ey = s * self.hx + c * self.hy
        return self.x - ex, self.x + ex, self.y - ey, self.y + ey

    @property
    def forward(self) -> tuple[float, float]:
        return math.cos(self.yaw), math.sin(self.yaw)


LABEL_WORDS = {"tv": "TV", "counter": "kitchen counter", "door": "door frame"}


@dataclass(frozen=True)
class Room:
    id: str  # e.g. "bedroom_1"
    kind: str  # living room, kitchen, bedroom, bathroom, office, hallway
    x0: float
    y0: float
    x1: float
    y1: float
    floor_colour: str
    floor_material: str

    @property
    def centre(self) -> tuple[float, float]:
        return (self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return self.x0 - margin <= x <= self.x1 + margin and self.y0 - margin <= y <= self.y1 + margin

    @property
    def words(self) -> str:
        return self.kind


@dataclass(frozen=True)
class Door:
    """A doorway in an axis-aligned wall line.

    ``axis="x"``: the wall runs along x at ``y = line``; ``axis="y"``: along y at ``x = line``.
    ``width`` is the clear opening between the jambs, centred at ``center`` along the wall.
    """

    uid: int
    axis: Literal["x", "y"]
    line: float
    center: float
    width: float
    rooms: tuple[str, str]
    colour: str

    @property
    def position(self) -> tuple[float, float]:
        return (self.center, self.line) if self.axis == "x" else (self.line, self.center)


@dataclass(frozen=True)
class Wall:
    """A solid wall box between two points on an axis-aligned line (centre line), full height."""

    x0: float
    y0: float
    x1: float
    y1: float
    thickness: float = WALL_THICKNESS
    height: float = WALL_HEIGHT

    @property
    def box(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax)."""
        t = self.thickness / 2
        return min(self.x0, self.x1) - t, max(self.x0, self.x1) + t, min(self.y0, self.y1) - t, max(self.y0, self.y1) + t


@dataclass(frozen=True)
class Layout:
    name: str
    seed: int
    width: float
    depth: float
    rooms: tuple[Room, ...]
    walls: tuple[Wall, ...]
    doors: tuple[Door, ...]
    furniture: tuple[Furniture, ...]
    spawn: tuple[float, float, float]  # x, y, yaw
    alias_pair: tuple[str, str] | None = None  # two look-alike rooms, if any
    wall_colour: str = "white"
    lights: tuple[tuple[float, float, float], ...] = field(default_factory=tuple)

    def room(self, room_id: str) -> Room:
        for r in self.rooms:
            if r.id == room_id:
                return r
        raise KeyError(f"{self.name}: no room {room_id!r}")

    def room_at(self, x: float, y: float) -> Room | None:
        """The room whose rectangle holds (x, y); doorway points go to the smaller room."""
        hits = [r for r in self.rooms if r.contains(x, y)]
        if not hits:
            return None
        return min(hits, key=lambda r: (r.x1 - r.x0) * (r.y1 - r.y0))

    def furniture_in(self, room_id: str) -> list[Furniture]:
        return [f for f in self.furniture if f.room == room_id]

    def doors_of(self, room_id: str) -> list[Door]:
        return [d for d in self.doors if room_id in d.rooms]

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


# ---- building the MjSpec ------------------------------------------------------------------------

def _ensure_materials(spec: mujoco.MjSpec) -> None:
    for name, kw in MATERIALS.items():
        mname = f"mat_{name}"
        if spec.material(mname) is None:
            m = spec.add_material(name=mname)
            m.specular = kw.get("specular", 0.5)
            m.shininess = kw.get("shininess", 0.5)
            if "emission" in kw:
                m.emission = kw["emission"]


def _add_prim(body: mujoco.MjsBody, name: str, p: Prim, collide: bool) -> mujoco.MjsGeom:
    rgba = PALETTE[p.colour]
    if p.shape == "box":
        label, *rest = name.split("/")
        g = add_box(body, label, *rest, pos=p.pos, half=p.size, rgba=rgba, yaw=p.yaw, material=f"mat_{p.material}")
    else:
        gtype = mujoco.mjtGeom.mjGEOM_CYLINDER if p.shape == "cylinder" else mujoco.mjtGeom.mjGEOM_SPHERE
        size = list(p.size) + [0.0] * (3 - len(p.size))
        g = body.add_geom(name=name, type=gtype, pos=list(p.pos), size=size, rgba=list(rgba),
                          material=f"mat_{p.material}")
    if not collide:
        g.contype = 0
        g.conaffinity = 0
    return g


def build_spec_into(layout: Layout, spec: mujoco.MjSpec) -> None:
    """Add the layout's floor, walls, door frames, furniture and lights to ``spec.worldbody``."""
    wb = spec.worldbody
    _ensure_materials(spec)
    add_floor(spec, half_extent=max(layout.width, layout.depth) / 2 + 5.0)
    # per-room floor finish: visual only, physics uses the plane
    for r in layout.rooms:
        g = add_box(wb, "floor", r.id, pos=((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2, 0.001),
                    half=((r.x1 - r.x0) / 2, (r.y1 - r.y0) / 2, 0.001), rgba=PALETTE[r.floor_colour],
                    material=f"mat_{r.floor_material}")
        g.contype = 0
        g.conaffinity = 0
    wall_rgba = PALETTE[layout.wall_colour]
    for i, w in enumerate(layout.walls):
        xmin, xmax, ymin, ymax = w.box
        add_box(wb, "wall", i, pos=((xmin + xmax) / 2, (ymin + ymax) / 2, w.height / 2),
                half=((xmax - xmin) / 2, (ymax - ymin) / 2, w.height / 2), rgba=wall_rgba, material="mat_paint")
    for d in layout.doors:
        for part, (pos, half) in _door_boxes(d).items():
            name_label = "wall" if part == "above" else "door"
            add_box(wb, name_label, f"d{d.uid}", part, pos=pos, half=half,
                    rgba=wall_rgba if part == "above" else PALETTE[d.colour],
                    material="mat_paint" if part == "above" else "mat_wood")
    for f in layout.furniture:
        for k, p in enumerate(f.parts):
            _add_prim(wb, geom_name(f.label, f.uid, p.part or k), p, collide=f.blocks)
    add_lights(spec, layout.lights)
    for i in range(len(layout.lights)):
        light = spec.light(f"light_{i}")
        light.cutoff = 80.0
        light.exponent = 1.0
        light.diffuse = [0.42, 0.41, 0.39]
        light.ambient = [0.06, 0.06, 0.06]
        light.specular = [0.1, 0.1, 0.1]


def _door_boxes(d: Door) -> dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """Jambs, header and the wall above a doorway: name -> (centre, half-extents)."""
    jamb = 0.05  # along the wall
    depth = WALL_THICKNESS / 2 + 0.025
    hdr = 0.08
    half_open = d.width / 2
    out = {}
    for side, sgn in (("left", -1), ("right", 1)):
        along = d.center + sgn * (half_open + jamb / 2)
        out[side] = _oriented(d, along, jamb / 2, depth, DOOR_HEIGHT / 2, DOOR_HEIGHT / 2)
    out["header"] = _oriented(d, d.center, half_open + jamb, depth, DOOR_HEIGHT + hdr / 2, hdr / 2)
    top = DOOR_HEIGHT + hdr
    out["above"] = _oriented(d, d.center, half_open + jamb, WALL_THICKNESS / 2, (top + WALL_HEIGHT) / 2,
                             (WALL_HEIGHT - top) / 2)
    return out


def _oriented(d: Door, along: float, half_along: float, half_across: float, z: float, hz: float):
    if d.axis == "x":
        return (along, d.line, z), (half_along, half_across, hz)
    return (d.line, along, z), (half_across, half_along, hz)


def door_jamb_rects(d: Door) -> list[tuple[float, float, float, float]]:
    """(xmin, xmax, ymin, ymax) of the two jambs (they block the robot)."""
    out = []
    for part in ("left", "right"):
        (cx, cy, _), (hx, hy, _) = _door_boxes(d)[part]
        out.append((cx - hx, cx + hx, cy - hy, cy + hy))
    return out


def rotate_local(x: float, y: float, yaw: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x - s * y, s * x + c * y


def snap_yaw(yaw: float) -> float:
    """Round to a multiple of pi/2 in (-pi, pi]."""
    k = int(round(yaw / (math.pi / 2))) % 4
    return [0.0, math.pi / 2, math.pi, -math.pi / 2][k]


__all__ = [
    "Prim", "Furniture", "Room", "Door", "Wall", "Layout", "PALETTE", "MATERIALS", "build_spec_into",
    "door_jamb_rects", "WALL_HEIGHT", "WALL_THICKNESS", "DOOR_HEIGHT", "MIN_DOOR_WIDTH",
]
