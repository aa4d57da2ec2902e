"""A corridor with side rooms: the built-in world of the odometry benchmark.

Plan (metres, world frame, the robot spawns at the origin looking along +x)::

    y
    5 +           +-----------+ room A (target)
      |  room B   |  table, shelf, sofa
      +--door-----+----door---+--------+
    1 |   corridor (2 m wide, x -1 .. 12), pilasters, bench, cabinet, plant |
   -1 +-------door--------------door---+
      |        room C          | room D |

The corridor is deliberately *not* a featureless tube: pilasters at irregular spacing, protruding
door frames, furniture along the walls and a closed far end give depth-only ICP something to lock
onto along the corridor axis (a straight smooth tube is degenerate along its axis for any
geometry-only registration). The route (:attr:`CorridorWorld.route`) runs 7.5 m down the corridor
and turns left through the doorway into room A: 10.1 m in all.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco

from talk2escape.sim.worlds.base import Pose2D, add_box, add_floor, add_lights

WALL_H = 1.2  # half height: 2.4 m walls
WALL_T = 0.05  # half thickness
WALL_RGBA = (0.86, 0.85, 0.8, 1.0)
FRAME_RGBA = (0.55, 0.4, 0.28, 1.0)

# doorways: (wall, x_centre, width); wall "north" is y = +1, "south" y = -1
DOORS = (("north", 2.5, 1.0), ("north", 7.5, 1.2), ("south", 4.5, 1.0), ("south", 10.0, 1.0))
ROUTE = ((3.5, 0.0), (7.5, 0.0), (7.5, 1.0), (7.5, 2.6))


def _wall_x(wb, name: str, y: float, x0: float, x1: float, gaps: list[tuple[float, float]]) -> None:
    """A wall along x at ``y`` from x0 to x1 with door gaps [(xa, xb), ...]."""
    cuts = [x0] + [v for g in sorted(gaps) for v in g] + [x1]
    for i in range(0, len(cuts), 2):
        a, b = cuts[i], cuts[i + 1]
        if b - a > 1e-3:
            add_box(wb, "wall", name, i // 2, pos=((a + b) / 2, y, WALL_H), half=((b - a) / 2, WALL_T, WALL_H),
                    rgba=WALL_RGBA)


def _wall_y(wb, name: str, x: float, y0: float, y1: float) -> None:
    add_box(wb, "wall", name, pos=(x, (y0 + y1) / 2, WALL_H), half=(WALL_T, (y1 - y0) / 2, WALL_H), rgba=WALL_RGBA)


@dataclass
class CorridorWorld:
    name: str = "corridor"
    spawn: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    route: tuple[tuple[float, float], ...] = ROUTE  # waypoints after the spawn, world frame

    def add_to(self, spec: mujoco.MjSpec) -> None:
        wb = spec.worldbody
        add_floor(spec, half_extent=20.0)
        add_lights(spec, [(x, 0.0, 2.3) for x in (0.0, 4.0, 8.0, 11.0)] + [(7.5, 3.0, 2.3), (3.0, -3.0, 2.3)])
        gaps = {"north": [], "south": []}
        for wall, xc, w in DOORS:
            gaps[wall].append((xc - w / 2, xc + w / 2))
        # corridor walls (x -1.1 .. 12.1) and its closed ends
        _wall_x(wb, "corridor_n", 1.0 + WALL_T, -1.1, 12.1, gaps["north"])
        _wall_x(wb, "corridor_s", -1.0 - WALL_T, -1.1, 12.1, gaps["south"])
        _wall_y(wb, "corridor_w", -1.1, -1.1, 1.1)
        _wall_y(wb, "corridor_e", 12.1, -1.1, 1.1)
        # rooms: B (x 1..5, y 1..4.5), A (x 5..10, y 1..5), C (x 2..7, y -4.5..-1), D (x 7..12, y -4..-1)
        _wall_x(wb, "room_b_n", 4.5, 1.0, 5.0, [])
        _wall_y(wb, "room_b_w", 1.0, 1.0, 4.5)
        _wall_y(wb, "room_ab", 5.0, 1.0, 5.0)
        _wall_x(wb, "room_a_n", 5.0, 5.0, 10.0, [])
        _wall_y(wb, "room_a_e", 10.0, 1.0, 5.0)
        _wall_x(wb, "room_c_s", -4.5, 2.0, 7.0, [])
        _wall_y(wb, "room_c_w", 2.0, -4.5, -1.0)
        _wall_y(wb, "room_cd", 7.0, -4.5, -1.0)
        _wall_x(wb, "room_d_s", -4.0, 7.0, 12.1, [])
        # protruding door frames (both faces of the wall)
        for i, (wall, xc, w) in enumerate(DOORS):
            y = (1.0 + WALL_T) if wall == "north" else (-1.0 - WALL_T)
            for side in (-1, 1):
                add_box(wb, "door_frame", i, side, pos=(xc + side * (w / 2 + 0.04), y, 1.05),
                        half=(0.04, WALL_T + 0.06, 1.05), rgba=FRAME_RGBA)
        # pilasters along the corridor at irregular spacing (different depths and widths)
        for i, (x, side, depth, width) in enumerate([(0.6, 1, 0.12, 0.25), (1.4, -1, 0.18, 0.3), (3.6, -1, 0.1, 0.2),
                                                     (4.1, 1, 0.15, 0.35), (5.9, -1, 0.12, 0.25),
                                                     (6.3, 1, 0.2, 0.3), (8.7, 1, 0.12, 0.4), (8.9, -1, 0.16, 0.2),
                                                     (11.0, 1, 0.1, 0.3), (11.5, -1, 0.14, 0.3)]):
            y = side * (1.0 - depth / 2)
            add_box(wb, "pilaster", i, pos=(x, y, WALL_H), half=(width / 2, depth / 2, WALL_H), rgba=(0.8, 0.79, 0.74, 1))
        # corridor furniture, all against the walls (|y| > 0.6 keeps the centre free)
        add_box(wb, "bench", 0, pos=(2.3, -0.8, 0.23), half=(0.6, 0.18, 0.23), rgba=(0.45, 0.3, 0.2, 1))
        add_box(wb, "cabinet", 0, pos=(5.4, 0.78, 0.5), half=(0.3, 0.2, 0.5), rgba=(0.3, 0.35, 0.5, 1))
        add_box(wb, "shoe_rack", 0, pos=(10.9, -0.8, 0.3), half=(0.45, 0.16, 0.3), rgba=(0.6, 0.5, 0.35, 1))
        wb.add_geom(name="plant/0/pot", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[6.8, -0.72, 0.25],
                    size=[0.2, 0.25, 0], rgba=[0.5, 0.32, 0.2, 1])
        wb.add_geom(name="plant/0/leaves", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[6.8, -0.72, 0.8],
                    size=[0.32, 0, 0], rgba=[0.15, 0.55, 0.2, 1])
        add_box(wb, "radiator", 0, pos=(9.6, 0.92, 0.35), half=(0.4, 0.05, 0.25), rgba=(0.9, 0.9, 0.92, 1))
        # room A (target): table with legs, shelf, sofa
        add_box(wb, "table", 0, "top", pos=(7.0, 3.7, 0.74), half=(0.6, 0.4, 0.03), rgba=(0.7, 0.55, 0.35, 1))
        for j, (dx, dy) in enumerate([(-0.55, -0.35), (0.55, -0.35), (-0.55, 0.35), (0.55, 0.35)]):
            add_box(wb, "table", 0, "leg", j, pos=(7.0 + dx, 3.7 + dy, 0.36), half=(0.03, 0.03, 0.36),
                    rgba=(0.6, 0.45, 0.3, 1))
        add_box(wb, "bookshelf", 0, pos=(9.75, 3.2, 0.9), half=(0.2, 0.6, 0.9), rgba=(0.2, 0.3, 0.7, 1))
        add_box(wb, "sofa", 0, "seat", pos=(5.6, 3.0, 0.22), half=(0.4, 0.8, 0.22), rgba=(0.75, 0.15, 0.12, 1))
        add_box(wb, "sofa", 0, "back", pos=(5.25, 3.0, 0.5), half=(0.1, 0.8, 0.3), rgba=(0.7, 0.12, 0.1, 1))
        add_box(wb, "armchair", 0, pos=(8.6, 4.4, 0.3), half=(0.35, 0.35, 0.3), rgba=(0.3, 0.5, 0.3, 1))
        # room B, C, D: a few boxes so that views through their doorways show structure
        add_box(wb, "bed", 0, pos=(3.0, 3.6, 0.25), half=(1.0, 0.7, 0.25), rgba=(0.5, 0.6, 0.8, 1))
        add_box(wb, "wardrobe", 0, pos=(1.35, 2.2, 1.0), half=(0.3, 0.6, 1.0), rgba=(0.5, 0.4, 0.3, 1))
        add_box(wb, "desk", 0, pos=(4.5, -3.9, 0.38), half=(0.7, 0.35, 0.38), rgba=(0.65, 0.6, 0.5, 1))
        add_box(wb, "washing_machine", 0, pos=(10.0, -3.5, 0.42), half=(0.3, 0.3, 0.42), rgba=(0.92, 0.92, 0.92, 1))
