"""What a world is: something that adds its floor, walls, objects and lights to an MjSpec.

Worlds never add the robot; :mod:`talk2escape.sim.scene` composes robot, payload and world.
Every visible geom is named with :func:`talk2escape.sim.semantics.geom_name` so the camera's
segmentation can name it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, Sequence

import mujoco
import numpy as np

from talk2escape.sim.semantics import geom_name


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float = 0.0


class World(Protocol):
    name: str

    def add_to(self, spec: mujoco.MjSpec) -> None:
        """Add floor, walls, objects and lights to ``spec.worldbody``."""

    @property
    def spawn(self) -> Pose2D:
        """A default start pose for the robot (episodes override it)."""


def add_box(
    parent: mujoco.MjsBody,
    label: str,
    *ids: object,
    pos: Sequence[float],
    half: Sequence[float],
    rgba: Sequence[float],
    yaw: float = 0.0,
    friction: float | None = None,
    material: str | None = None,
) -> mujoco.MjsGeom:
    g = parent.add_geom(
        name=geom_name(label, *ids),
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=list(pos),
        size=list(half),
        rgba=list(rgba),
    )
    if yaw:
        g.quat = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    if friction is not None:
        g.friction = [friction, 0.005, 0.0001]
    if material:
        g.material = material
    return g


def add_floor(spec: mujoco.MjSpec, half_extent: float = 30.0, friction: float = 0.8) -> None:
    """A checker floor (texture helps visual odometry and humans reading the images)."""
    if spec.texture("floor_tex") is None:
        spec.add_texture(
            name="floor_tex",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            rgb1=[0.55, 0.5, 0.45],
            rgb2=[0.45, 0.42, 0.38],
            width=256,
            height=256,
        )
        mat = spec.add_material(name="floor_mat", texrepeat=[2 * half_extent, 2 * half_extent])
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_tex"
    spec.worldbody.add_geom(
        name=geom_name("floor"),
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[half_extent, half_extent, 0.05],
        material="floor_mat",
        friction=[friction, 0.005, 0.0001],
    )


def add_lights(spec: mujoco.MjSpec, positions: Sequence[Sequence[float]] = ((0, 0, 3.0),)) -> None:
    for i, p in enumerate(positions):
        spec.worldbody.add_light(
            name=f"light_{i}", pos=list(p), dir=[0, 0, -1], diffuse=[0.6, 0.6, 0.6], castshadow=False
        )


@dataclass
class EmptyWorld:
    """A flat floor and nothing else: locomotion benchmarks."""

    name: str = "empty"
    floor_friction: float = 0.8
    spawn: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))

    def add_to(self, spec: mujoco.MjSpec) -> None:
        add_floor(spec, friction=self.floor_friction)
        add_lights(spec, [(0, 0, 4.0), (5, 5, 4.0)])


@dataclass
class DemoRoom:
    """A 6 m x 6 m room with a few labelled objects around the robot (views demo, tests)."""

    name: str = "demo_room"
    spawn: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))

    def add_to(self, spec: mujoco.MjSpec) -> None:
        wb = spec.worldbody
        add_floor(spec)
        add_lights(spec, [(0, 0, 2.8), (2, 2, 2.8), (-2, -2, 2.8)])
        wall_rgba = (0.85, 0.85, 0.8, 1)
        for i, (pos, half) in enumerate(
            [((3.0, 0, 1.25), (0.05, 3.0, 1.25)), ((-3.0, 0, 1.25), (0.05, 3.0, 1.25)),
             ((0, 3.0, 1.25), (3.0, 0.05, 1.25)), ((0, -3.0, 1.25), (3.0, 0.05, 1.25))]
        ):
            add_box(wb, "wall", i, pos=pos, half=half, rgba=wall_rgba)
        # front: a red sofa; left: a green plant; back: a blue bookshelf; right: a yellow table
        add_box(wb, "sofa", 0, "seat", pos=(2.4, 0, 0.22), half=(0.4, 0.9, 0.22), rgba=(0.75, 0.15, 0.12, 1))
        add_box(wb, "sofa", 0, "back", pos=(2.75, 0, 0.5), half=(0.1, 0.9, 0.3), rgba=(0.7, 0.12, 0.1, 1))
        wb.add_geom(name="plant/0/pot", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[0, 2.4, 0.2],
                    size=[0.18, 0.2, 0], rgba=[0.45, 0.3, 0.2, 1])
        wb.add_geom(name="plant/0/leaves", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[0, 2.4, 0.7],
                    size=[0.35, 0, 0], rgba=[0.15, 0.6, 0.2, 1])
        add_box(wb, "bookshelf", 0, pos=(-2.75, 0, 0.9), half=(0.2, 0.6, 0.9), rgba=(0.2, 0.3, 0.75, 1))
        add_box(wb, "table", 0, pos=(0, -2.3, 0.37), half=(0.5, 0.35, 0.37), rgba=(0.85, 0.75, 0.2, 1))


@dataclass
class OpenRoom:
    """An empty 8 m x 8 m room: walls only (they give the depth odometry something to see)."""

    name: str = "open_room"
    half: float = 4.0
    spawn: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))

    def add_to(self, spec: mujoco.MjSpec) -> None:
        add_floor(spec)
        add_lights(spec, [(0, 0, 3.0), (2.5, 2.5, 3.0), (-2.5, -2.5, 3.0), (2.5, -2.5, 3.0), (-2.5, 2.5, 3.0)])
        h = self.half
        colours = [(0.85, 0.8, 0.7, 1), (0.7, 0.8, 0.85, 1), (0.8, 0.85, 0.7, 1), (0.85, 0.7, 0.75, 1)]
        for i, (pos, size) in enumerate([((h, 0, 1.2), (0.05, h, 1.2)), ((-h, 0, 1.2), (0.05, h, 1.2)),
                                         ((0, h, 1.2), (h, 0.05, 1.2)), ((0, -h, 1.2), (h, 0.05, 1.2))]):
            add_box(spec.worldbody, "wall", i, pos=pos, half=size, rgba=colours[i])
        # a few pillars break the symmetry of the room, and pilasters at irregular spacing along the
        # walls give the depth odometry structure to register against (a bare flat wall leaves the
        # motion along it unobservable, as it would for kiss-icp on the real robot)
        for i, (x, y) in enumerate([(3.2, 3.2), (-3.2, 2.6), (2.4, -3.3)]):
            add_box(spec.worldbody, "pillar", i, pos=(x, y, 0.6), half=(0.15, 0.15, 0.6), rgba=(0.4, 0.4, 0.45, 1))
        k = 0
        for wall, offsets in enumerate([(-2.9, -1.2, 0.3, 2.2), (-2.5, -0.6, 1.1, 2.7), (-3.0, -1.5, 0.2, 1.9),
                                        (-2.2, -0.4, 1.4, 3.1)]):
            for o in offsets:
                x, y, hx, hy = {0: (h - 0.1, o, 0.06, 0.12), 1: (-h + 0.1, o, 0.06, 0.12),
                                2: (o, h - 0.1, 0.12, 0.06), 3: (o, -h + 0.1, 0.12, 0.06)}[wall]
                add_box(spec.worldbody, "pilaster", k, pos=(x, y, 1.0), half=(hx, hy, 1.0), rgba=(0.6, 0.58, 0.55, 1))
                k += 1


def random_targets(n: int, seed: int, half: float = 4.0, margin: float = 0.9, min_d: float = 1.0,
                   max_d: float = 4.0) -> list[np.ndarray]:
    """A chain of targets, each 1-4 m from the previous one, inside the room's free area."""
    rng = np.random.default_rng(seed)
    pts, cur = [], np.zeros(2)
    lim = half - margin
    while len(pts) < n:
        d, a = rng.uniform(min_d, max_d), rng.uniform(-math.pi, math.pi)
        p = cur + d * np.array([math.cos(a), math.sin(a)])
        if np.all(np.abs(p) <= lim):
            pts.append(p)
            cur = p
    return pts
