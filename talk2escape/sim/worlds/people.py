"""Persons walking between the rooms of a house: the reality stand-in's ``people`` key (``sim/reality.py``).

A person is a capsule (:data:`PERSON_RADIUS` 0.25 m, :data:`PERSON_HEIGHT` 1.70 m tall, 70 kg, segmentation label
``person``) on two slide joints (world x and y), so its position is part of ``qpos``: the camera sees it wherever
the physics has it (the bridge's render process gets ``qpos`` snapshots), the robot's camera latency included.
It is moved kinematically: before every physics step its joints are set to the position and velocity of its
path at the person's own clock. Its contacts with the robot are real: walking into the robot, the capsule
pushes it with whatever force the contact solver needs. A person presses on only up to :data:`PUSH_LIMIT_N`:
while a contact pushes back harder (the robot against a wall, or braced), the person's clock stands still
(it waits), and walks on once the push eases. Persons do not avoid the robot or each other (contacts between
persons are off).

Paths (:func:`plan_people`, seeded): each person tours :data:`ROOMS_PER_TOUR` rooms of the house in a seeded
order and returns to the first, a closed loop repeated forever: a random free point in each room, the geodesic
between them on the house's occupancy grid (walls, door jambs, blocking furniture; the glass door leaves of
``reflective`` when set) inflated by :data:`PLAN_RADIUS` 0.35 m, i.e. 0.10 m clear of everything, so a capsule
never enters a wall. Walking speed per person uniform in :data:`SPEED_RANGE` 0.8-1.4 m/s (indoor walking; 1.2
m/s is the typical adult pace), a pause uniform in :data:`DWELL_RANGE` 1-4 s at each room point. A person starts
at least :data:`MIN_START_DISTANCE` 1.5 m from the robot's start and from the other persons.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Sequence

import mujoco
import numpy as np
from scipy import ndimage

from talk2escape.navigation.geodesic import GeodesicMap, OccupancyGrid, inflate
from talk2escape.sim.semantics import geom_name
from talk2escape.sim.worlds.layout import Layout
from talk2escape.sim.worlds.occupancy import DEFAULT_RESOLUTION, _fill_rect, rasterize

LABEL = "person"
PERSON_RADIUS = 0.25  # m: shoulders ~0.45-0.50 m wide
PERSON_HEIGHT = 1.70  # m
PERSON_MASS = 70.0  # kg (only felt by the contact solver: the joints are driven)
FLOOR_GAP = 0.02  # m between the capsule's bottom and the floor (no floor contact)
SPEED_RANGE = (0.8, 1.4)  # m/s
DWELL_RANGE = (1.0, 4.0)  # s stopped at each room point
PLAN_RADIUS = 0.35  # m: paths keep this far from every obstacle's grid cells (capsule + 0.10 m)
MIN_START_DISTANCE = 1.5  # m from the robot's start and between persons at t = 0
ROOMS_PER_TOUR = 5
PUSH_LIMIT_N = 60.0  # N: a bump, not a shove (a walker who runs into something stops pressing); beyond it, waits
NEAR_ROBOT_M = 1.2  # m between a person's and the robot base's centre within which contacts are looked at
CLOTHES = ((0.16, 0.20, 0.40, 1.0), (0.55, 0.12, 0.12, 1.0), (0.22, 0.40, 0.25, 1.0), (0.35, 0.35, 0.38, 1.0),
           (0.70, 0.55, 0.20, 1.0))
PEOPLE_STREAM = 0x9E0F1E  # seeds the people's draws apart from anything else drawn with the same seed


@dataclass(eq=False)
class PersonPath:
    """A walk: ``points`` (K, 2) visited in order at ``speed`` m/s, stopping ``dwell[k]`` s at point k on arrival
    (the first point's dwell comes first). ``loop``: back to the first point and round again forever; otherwise
    the person stays at the last point."""

    points: np.ndarray
    speed: float
    dwell: np.ndarray | None = None
    loop: bool = True
    _knots: np.ndarray = field(init=False, repr=False)  # time each point's dwell starts, and the end

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, float).reshape(-1, 2)
        if len(self.points) < 1:
            raise ValueError("a person's path needs at least one point")
        if not self.speed > 0:
            raise ValueError(f"a person's speed must be > 0, got {self.speed}")
        k = len(self.points)
        self.dwell = np.zeros(k) if self.dwell is None else np.asarray(self.dwell, float).reshape(k)
        nxt = np.roll(self.points, -1, axis=0) if self.loop else np.vstack([self.points[1:], self.points[-1:]])
        legs = nxt - self.points
        lengths = np.linalg.norm(legs, axis=1)
        self._knots = np.concatenate([[0.0], np.cumsum(self.dwell + lengths / self.speed)])
        # plain floats for at(), which runs for every person at every physics step
        self._t = self._knots.tolist()
        self._p = self.points.tolist()
        self._d = self.dwell.tolist()
        self._len = lengths.tolist()
        self._u = [(float(x / n), float(y / n)) if n > 1e-9 else (0.0, 0.0) for (x, y), n in zip(legs, lengths)]

    @property
    def period(self) -> float:
        """s of one round (``loop``) or of the whole walk."""
        return self._t[-1]

    @property
    def length(self) -> float:
        return float(sum(self._len))

    def at(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Position (x, y) and velocity (vx, vy) at ``t`` s of the person's clock."""
        T = self._t[-1]
        if T <= 0.0:
            return tuple(self._p[0]), (0.0, 0.0)
        if self.loop:
            t = t % T
        elif t >= T:
            return tuple(self._p[-1]), (0.0, 0.0)
        i = min(bisect_right(self._t, t) - 1, len(self._p) - 1)
        x, y = self._p[i]
        walked = (t - self._t[i] - self._d[i]) * self.speed
        if walked <= 0.0 or self._len[i] <= 1e-9:
            return (x, y), (0.0, 0.0)
        ux, uy = self._u[i]
        w = min(walked, self._len[i])
        return (x + ux * w, y + uy * w), (ux * self.speed, uy * self.speed)


# ---- planning -----------------------------------------------------------------------------------------

def people_grid(layout: Layout, extra_rects: Sequence[tuple[float, float, float, float]] = ()) -> OccupancyGrid:
    """The house's occupancy (walls, jambs, blocking furniture, outside) with ``extra_rects`` filled, not inflated."""
    raw = rasterize(layout, DEFAULT_RESOLUTION)
    occ = raw.occupied.copy()
    for rect in extra_rects:
        _fill_rect(occ, raw.origin, raw.resolution, rect)
    return OccupancyGrid(occ, raw.origin, raw.resolution)


def plan_people(layout: Layout, n: int, seed: int, start_xy: Sequence[float],
                extra_rects: Sequence[tuple[float, float, float, float]] = ()) -> list[PersonPath]:
    """``n`` seeded closed tours through the rooms of ``layout`` (see the module docstring); fewer when the house
    has fewer than two rooms a person fits into."""
    if n <= 0:
        return []
    gmap = GeodesicMap(inflate(people_grid(layout, extra_rects), PLAN_RADIUS))
    grid = gmap.grid
    rng = np.random.default_rng([PEOPLE_STREAM, int(seed), int(layout.seed)])
    # the largest connected free region only (a pocket behind furniture is no room to walk to)
    labels, count = ndimage.label(grid.free)
    if count == 0:
        return []
    main = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    centres = grid.cell_to_world(np.argwhere(labels == main))
    cells: dict[str, np.ndarray] = {}
    for r in layout.rooms:
        inside = (centres[:, 0] > r.x0 + 0.1) & (centres[:, 0] < r.x1 - 0.1) & \
                 (centres[:, 1] > r.y0 + 0.1) & (centres[:, 1] < r.y1 - 0.1)
        if inside.any():
            cells[r.id] = centres[inside]
    ids = list(cells)
    if len(ids) < 2:
        return []
    start = np.asarray(start_xy, float)[:2]
    out: list[PersonPath] = []
    firsts: list[np.ndarray] = []
    for _ in range(n):
        speed = float(rng.uniform(*SPEED_RANGE))
        first = None
        for _try in range(200):
            room = ids[int(rng.integers(len(ids)))]
            p = cells[room][int(rng.integers(len(cells[room])))]
            if np.linalg.norm(p - start) >= MIN_START_DISTANCE and all(
                    np.linalg.norm(p - q) >= MIN_START_DISTANCE for q in firsts):
                first = (room, p)
                break
        if first is None:
            break
        tour = [first]
        while len(tour) < ROOMS_PER_TOUR:
            room = ids[int(rng.integers(len(ids)))]
            if room != tour[-1][0]:
                tour.append((room, cells[room][int(rng.integers(len(cells[room])))]))
        if tour[-1][0] == tour[0][0]:  # the loop closes onto the first room: leave out the doubled visit
            tour.pop()
        points, dwell = [], []
        for k, (_room, p) in enumerate(tour):
            q = tour[(k + 1) % len(tour)][1]
            leg = gmap.path(p, q, smooth=True)
            if len(leg) == 0:
                raise RuntimeError(f"{layout.name}: no path for a person between {p} and {q}")
            points.extend(leg[:-1])
            dwell.extend([float(rng.uniform(*DWELL_RANGE))] + [0.0] * (len(leg) - 2))
        firsts.append(first[1])
        out.append(PersonPath(np.array(points), speed, np.array(dwell), loop=True))
    return out


# ---- the bodies and their driver ----------------------------------------------------------------------

def person_body(i: int) -> str:
    return f"person_{i}"


def add_people(spec: mujoco.MjSpec, paths: Sequence[PersonPath]) -> list[float]:
    """One capsule body per path at the end of the worldbody (its joints' qpos come after the robot's); returns
    the initial qpos of those joints (x, y per person), for the keyframes."""
    half = (PERSON_HEIGHT - FLOOR_GAP) / 2 - PERSON_RADIUS
    qpos0: list[float] = []
    for i, path in enumerate(paths):
        body = spec.worldbody.add_body(name=person_body(i))
        for axis, name in (([1, 0, 0], "x"), ([0, 1, 0], "y")):
            body.add_joint(name=f"{person_body(i)}_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
        body.add_geom(name=geom_name(LABEL, i), type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[PERSON_RADIUS, half, 0],
                      pos=[0, 0, FLOOR_GAP + PERSON_RADIUS + half], rgba=list(CLOTHES[i % len(CLOTHES)]),
                      mass=PERSON_MASS)
        (x, y), _ = path.at(0.0)
        qpos0 += [float(x), float(y)]
    for i in range(len(paths)):
        for j in range(i + 1, len(paths)):
            spec.add_exclude(bodyname1=person_body(i), bodyname2=person_body(j))
    return qpos0


class PeopleDriver:
    """Sets the persons' joints to their paths before every physics step (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, paths: Sequence[PersonPath]):
        self.paths = list(paths)
        n = len(self.paths)
        self._qadr = [[int(model.jnt_qposadr[model.joint(f"{person_body(i)}_{a}").id]) for a in "xy"] for i in range(n)]
        self._vadr = [[int(model.jnt_dofadr[model.joint(f"{person_body(i)}_{a}").id]) for a in "xy"] for i in range(n)]
        self.geoms = np.array([model.geom(geom_name(LABEL, i)).id for i in range(n)], int)
        self._gmin, self._gmax = int(self.geoms.min()), int(self.geoms.max())
        self.clock = [0.0] * n
        self.waited_s = [0.0] * n  # s each person stood pressed against something
        self._f6 = np.zeros(6)

    def reset(self) -> None:
        self.clock = [0.0] * len(self.paths)
        self.waited_s = [0.0] * len(self.paths)

    def contact_force(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """N of normal contact force on each person (from the last physics step)."""
        out = np.zeros(len(self.paths))
        if data.ncon == 0:
            return out
        pairs = data.contact.geom
        mine = (pairs >= self._gmin) & (pairs <= self._gmax)
        hits = np.flatnonzero(mine[:, 0] | mine[:, 1])
        for k in hits:
            mujoco.mj_contactForce(model, data, int(k), self._f6)
            for g in pairs[k][mine[k]]:
                out[int(np.flatnonzero(self.geoms == g)[0])] += abs(self._f6[0])
        return out

    def pre_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        dt = model.opt.timestep
        qpos, qvel = data.qpos, data.qvel
        # the robot (its base at qpos[0:2]) is the only thing that moves into a person's way: forces only near it
        rx, ry = qpos[0], qpos[1]
        near = any((qpos[a] - rx) ** 2 + (qpos[b] - ry) ** 2 < NEAR_ROBOT_M ** 2 for a, b in self._qadr)
        pressed = self.contact_force(model, data) > PUSH_LIMIT_N if near else None
        for i, path in enumerate(self.paths):
            (x, y), (vx, vy) = path.at(self.clock[i])
            if pressed is not None and pressed[i]:  # wait where the path has it: hold still until the push eases
                vx = vy = 0.0
                self.waited_s[i] += dt
            else:
                self.clock[i] += dt
            (ax, ay), (bx, by) = self._qadr[i], self._vadr[i]
            qpos[ax], qpos[ay], qvel[bx], qvel[by] = x, y, vx, vy

    def positions(self, data: mujoco.MjData) -> np.ndarray:
        """(N, 2) where the persons are."""
        return np.array([[data.qpos[a], data.qpos[b]] for a, b in self._qadr]).reshape(-1, 2)


def straight_walk(a: Sequence[float], b: Sequence[float], speed: float = 1.2, dwell: float = 0.0) -> PersonPath:
    """A person walking from ``a`` to ``b`` once and standing there (tests, demos); ``dwell`` s before leaving."""
    return PersonPath(np.array([a, b], float), speed, np.array([dwell, 0.0]), loop=False)


__all__ = ["PersonPath", "PeopleDriver", "plan_people", "add_people", "people_grid", "straight_walk", "LABEL",
           "PERSON_RADIUS", "PERSON_HEIGHT", "SPEED_RANGE", "DWELL_RANGE", "PLAN_RADIUS", "PUSH_LIMIT_N"]
