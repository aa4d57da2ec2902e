"""Furniture templates for the procedural houses: each a group of primitive parts in its own frame (x forward,
away from the wall; y to the object's left), drawn with a seeded generator for its proportions."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

HALF_PI = math.pi / 2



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
