"""Glass doors and mirrors: the reality stand-in's ``reflective`` key (``sim/reality.py``).

What an active-stereo depth camera (the D435) does with them, and how the simulator plays it:

* **Glass doors.** :data:`N_GLASS_DOORS` seeded doorways of the house hold an all-glass door leaf (no frame),
  swung open by 90 degrees and standing at one jamb, perpendicular to the wall: 0.02 m thick, the opening's
  width less 0.05 m, 2.02 m tall. It is physical (a collision box the robot and the persons bump into; not in
  any map the robot is given) and tinted in the RGB image, but the depth camera looks through it: the leaf is
  drawn in the colour pass only (geom group :data:`GLASS_GEOM_GROUP`, left out of the flat pass that gives depth
  and segmentation), so depth and labels read what is behind the pane.
* **Mirrors.** The house's own mirrors (over the bathroom basins) and :data:`N_WALL_MIRRORS` seeded full-length
  wall mirrors (0.6 m wide, 0.3-1.9 m above the floor, on a free stretch of a room's wall) reflect the camera's
  rays: on a pixel whose rendered depth is the mirror's (the mirror is the nearest surface there, within 2 cm +
  1 %), the depth becomes that of the reflected scene, i.e. the planar depth of the mirror image of what the
  reflected ray hits: the distance to the mirror plus the reflected ray's way on, always further than the wall.
  The reflected ray is traced through the house's walls, door jambs and floor (an occupancy grid of 0.05 m with
  its distance transform; furniture, persons and the robot itself are left out of the reflection); it reads 0
  (no return) when it leaves over the 2.5 m walls (no ceiling), grazes a wall for longer than the trace allows,
  or ends beyond ``camera.depth_max``. The mirror geoms stay in the RGB (silver, specular) and the segmentation
  (label ``mirror``). Computed from the camera pose the simulator knows and the mirrors' known rectangles, on
  every served depth image (``SimGo2.grab_frame`` and ``grab_depth``), before the camera faults' noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np
from scipy import ndimage

from talk2escape.navigation.geodesic import DEFAULT_ROBOT_RADIUS, OccupancyGrid, inflate
from talk2escape.sim.semantics import geom_name
from talk2escape.sim.worlds.layout import DOOR_HEIGHT, WALL_HEIGHT, WALL_THICKNESS, Layout, door_jamb_rects
from talk2escape.sim.worlds.occupancy import DEFAULT_RESOLUTION, _fill_rect, rasterize

GLASS_GEOM_GROUP = 5  # drawn in the colour pass only (sim/camera.py)
GLASS_LABEL = "glass_door"
MIRROR_LABEL = "mirror"
N_GLASS_DOORS = 2
N_WALL_MIRRORS = 2
GLASS_THICKNESS = 0.02
GLASS_RGBA = (0.70, 0.85, 0.90, 0.22)
MIRROR_RGBA = (0.80, 0.82, 0.85, 1.0)
WALL_MIRROR_HALF_WIDTH = 0.30
WALL_MIRROR_Z = (0.30, 1.90)
JAMB_DEPTH = WALL_THICKNESS / 2 + 0.025  # m from the wall's centre line to a jamb's face (layout._door_boxes)
MATCH_TOL = (0.02, 0.01)  # m + share of depth within which a pixel's depth is the mirror's
TRACE_STEPS = 96
REFLECT_STREAM = 0x4E1EC7


@dataclass(frozen=True)
class Mirror:
    """A reflecting rectangle in a vertical plane: ``centre`` on the reflecting face, ``normal`` (horizontal, unit)
    out of it into the room, ``along`` (horizontal, unit) the face's width direction."""

    centre: tuple[float, float, float]
    normal: tuple[float, float, float]
    along: tuple[float, float, float]
    half_width: float
    z0: float
    z1: float
    added: bool  # True: a wall mirror the reflective key adds (drawn by add_reflective); False: the house's own


@dataclass(frozen=True)
class GlassLeaf:
    """An open glass door leaf: an axis-aligned box (xmin, xmax, ymin, ymax) from the floor to ``height``."""

    door_uid: int
    rect: tuple[float, float, float, float]
    height: float = DOOR_HEIGHT - 0.03


def _overlap(a, b, margin: float = 0.0) -> bool:
    return a[0] < b[1] + margin and b[0] < a[1] + margin and a[2] < b[3] + margin and b[2] < a[3] + margin


def _rect_distance(rect, p) -> float:
    dx = max(rect[0] - p[0], 0.0, p[0] - rect[1])
    dy = max(rect[2] - p[1], 0.0, p[1] - rect[3])
    return float(np.hypot(dx, dy))


def _obstacles(layout: Layout, skip_door: int | None = None) -> list[tuple[float, float, float, float]]:
    """Walls, door jambs and every furniture footprint but rugs (wall-hung things included)."""
    return _structure(layout, skip_door) + _furniture(layout)


def _structure(layout: Layout, skip_door: int | None = None) -> list[tuple[float, float, float, float]]:
    out = [w.box for w in layout.walls]
    for d in layout.doors:
        if d.uid != skip_door:
            out += door_jamb_rects(d)
    return out


def _furniture(layout: Layout) -> list[tuple[float, float, float, float]]:
    return [f.footprint_world for f in layout.furniture if f.label != "rug"]


def house_mirrors(layout: Layout) -> list[Mirror]:
    """The layout's own mirror furniture as reflecting rectangles."""
    out = []
    for f in layout.furniture:
        if f.label != MIRROR_LABEL:
            continue
        room = layout.room(f.room)
        for p in f.parts:
            if p.shape != "box":
                continue
            n = np.array([np.cos(p.yaw), np.sin(p.yaw)])
            if np.dot(np.array(room.centre) - np.array(p.pos[:2]), n) < 0:
                n = -n
            face = np.array(p.pos[:2]) + n * p.size[0]
            along = np.array([-n[1], n[0]])
            out.append(Mirror((float(face[0]), float(face[1]), float(p.pos[2])), (float(n[0]), float(n[1]), 0.0),
                              (float(along[0]), float(along[1]), 0.0), float(p.size[1]), p.pos[2] - p.size[2],
                              p.pos[2] + p.size[2], added=False))
    return out


def _wall_mirrors(layout: Layout, rng: np.random.Generator, n: int) -> list[Mirror]:
    obstacles = _obstacles(layout)
    out: list[Mirror] = []
    taken: list[tuple[float, float, float, float]] = []  # the strips in front of the mirrors placed so far
    walls = [w for w in layout.walls if max(abs(w.x1 - w.x0), abs(w.y1 - w.y0)) >= 1.6]
    for _ in range(60 * max(n, 1)):
        if len(out) >= n or not walls:
            break
        w = walls[int(rng.integers(len(walls)))]
        horizontal = abs(w.y1 - w.y0) < 1e-9
        lo, hi = (min(w.x0, w.x1), max(w.x0, w.x1)) if horizontal else (min(w.y0, w.y1), max(w.y0, w.y1))
        a = float(rng.uniform(lo + 0.5, hi - 0.5))
        side = 1.0 if rng.random() < 0.5 else -1.0
        n_xy = np.array([0.0, side]) if horizontal else np.array([side, 0.0])
        line = w.y0 if horizontal else w.x0
        face = line + side * w.thickness / 2
        c = np.array([a, face]) if horizontal else np.array([face, a])
        front = c + n_xy * 0.3
        room = layout.room_at(*front)
        if room is None or not room.contains(*front, margin=-0.05):
            continue
        hw = WALL_MIRROR_HALF_WIDTH
        # the strip in front of the mirror: nothing stands or hangs there, no other mirror overlaps it
        if horizontal:
            strip = (a - hw - 0.1, a + hw + 0.1, min(face, face + side * 0.35), max(face, face + side * 0.35))
        else:
            strip = (min(face, face + side * 0.35), max(face, face + side * 0.35), a - hw - 0.1, a + hw + 0.1)
        inner = (strip[0] + 0.001, strip[1] - 0.001, strip[2] + 0.001, strip[3] - 0.001)
        if any(_overlap(inner, o) for o in obstacles if o != w.box) or any(
                _overlap(strip, t, 0.3) for t in taken):
            continue
        along = np.array([1.0, 0.0]) if horizontal else np.array([0.0, 1.0])
        z0, z1 = WALL_MIRROR_Z
        m = Mirror((float(c[0] + n_xy[0] * 0.01), float(c[1] + n_xy[1] * 0.01), (z0 + z1) / 2),
                   (float(n_xy[0]), float(n_xy[1]), 0.0), (float(along[0]), float(along[1]), 0.0), hw, z0, z1, True)
        taken.append(strip)
        out.append(m)
    return out


def _glass_leaves(layout: Layout, rng: np.random.Generator, n: int, start_xy) -> list[GlassLeaf]:
    out: list[GlassLeaf] = []
    doors = list(layout.doors)
    for k in rng.permutation(len(doors)):
        if len(out) >= n:
            break
        d = doors[int(k)]
        structure, furniture = _structure(layout, skip_door=d.uid), _furniture(layout)
        options = [(s, r) for s in (-1.0, 1.0) for r in (-1.0, 1.0)]
        for j in rng.permutation(len(options)):
            s, r = options[int(j)]
            edge = d.center + s * d.width / 2
            a0, a1 = sorted((edge - s * 0.005, edge - s * (0.005 + GLASS_THICKNESS)))
            c0, c1 = sorted((d.line + r * JAMB_DEPTH, d.line + r * (JAMB_DEPTH + d.width - 0.05)))
            rect = (a0, a1, c0, c1) if d.axis == "x" else (c0, c1, a0, a1)
            if any(_overlap(rect, o) for o in structure) or any(_overlap(rect, o, 0.05) for o in furniture) or any(
                    _overlap(rect, g.rect, 0.3) for g in out):
                continue
            if start_xy is not None and _rect_distance(rect, start_xy) < 0.6:
                continue
            mid = ((rect[0] + rect[1]) / 2, (rect[2] + rect[3]) / 2)
            room = layout.room_at(*mid)
            if room is None or room.kind == "hallway":  # a leaf swings into a room, never across the hallway
                continue
            if not _rooms_stay_connected(layout, [g.rect for g in out] + [rect]):
                continue
            out.append(GlassLeaf(d.uid, tuple(float(v) for v in rect)))
            break
    return out


def _main_region_per_room(layout: Layout, rects) -> dict[str, int]:
    """Cells of each room in the largest free region of the robot's planning grid (0.25 m inflation)."""
    raw = rasterize(layout, DEFAULT_RESOLUTION)
    occ = raw.occupied.copy()
    for rect in rects:
        _fill_rect(occ, raw.origin, raw.resolution, rect)
    grid = inflate(OccupancyGrid(occ, raw.origin, raw.resolution), DEFAULT_ROBOT_RADIUS)
    labels, n = ndimage.label(grid.free)
    if n == 0:
        return {}
    main = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    rows, cols = np.nonzero(labels == main)
    xy = grid.cell_to_world(np.stack([rows, cols], axis=1))
    return {r.id: int(np.sum((xy[:, 0] > r.x0) & (xy[:, 0] < r.x1) & (xy[:, 1] > r.y0) & (xy[:, 1] < r.y1)))
            for r in layout.rooms}


def _rooms_stay_connected(layout: Layout, rects) -> bool:
    before, after = _main_region_per_room(layout, []), _main_region_per_room(layout, rects)
    return all(after.get(k, 0) > 0 for k, v in before.items() if v > 0)


def plan_reflective(layout: Layout, seed: int, start_xy: Sequence[float] | None) -> tuple[list[Mirror], list[GlassLeaf]]:
    """The mirrors (the house's own, then the added wall mirrors) and glass door leaves, seeded; no leaf within
    0.6 m of ``start_xy`` (the robot starts free)."""
    rng = np.random.default_rng([REFLECT_STREAM, int(seed), int(layout.seed)])
    leaves = _glass_leaves(layout, rng, N_GLASS_DOORS, None if start_xy is None else np.asarray(start_xy, float)[:2])
    own = house_mirrors(layout)
    return own + _wall_mirrors(layout, rng, N_WALL_MIRRORS), leaves


def add_reflective(spec: mujoco.MjSpec, mirrors: Sequence[Mirror], leaves: Sequence[GlassLeaf]) -> None:
    """The added wall mirrors (visual: a 1 cm silver plate on the wall) and the glass leaves (physical)."""
    mat = "mat_glass" if spec.material("mat_glass") is not None else ""
    k = 0
    for m in mirrors:
        if not m.added:
            continue
        c, nrm = np.array(m.centre), np.array(m.normal)
        pos = c - nrm * 0.005
        half = [m.half_width, 0.005, (m.z1 - m.z0) / 2] if abs(nrm[1]) > 0.5 else [0.005, m.half_width, (m.z1 - m.z0) / 2]
        g = spec.worldbody.add_geom(name=geom_name(MIRROR_LABEL, f"wall{k}"), type=mujoco.mjtGeom.mjGEOM_BOX,
                                    pos=[float(pos[0]), float(pos[1]), (m.z0 + m.z1) / 2], size=half,
                                    rgba=list(MIRROR_RGBA), contype=0, conaffinity=0)
        if mat:
            g.material = mat
        k += 1
    for i, leaf in enumerate(leaves):
        x0, x1, y0, y1 = leaf.rect
        spec.worldbody.add_geom(name=geom_name(GLASS_LABEL, leaf.door_uid), type=mujoco.mjtGeom.mjGEOM_BOX,
                                pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.01 + leaf.height / 2],
                                size=[(x1 - x0) / 2, (y1 - y0) / 2, leaf.height / 2], rgba=list(GLASS_RGBA),
                                group=GLASS_GEOM_GROUP)


class MirrorDepth:
    """Replaces the depth of the pixels that see a mirror by the depth of the reflected scene (module docstring)."""

    def __init__(self, layout: Layout, mirrors: Sequence[Mirror], depth_min: float, depth_max: float):
        self.mirrors = list(mirrors)
        self.depth_min, self.depth_max = float(depth_min), float(depth_max)
        grid = rasterize(layout, DEFAULT_RESOLUTION, furniture=())  # walls, jambs and the outside
        self.res = grid.resolution
        self.origin = np.array(grid.origin)
        self.edt = (ndimage.distance_transform_edt(~grid.occupied) * self.res).astype(np.float32)

    def _clearance(self, xy: np.ndarray) -> np.ndarray:
        h, w = self.edt.shape
        col = np.floor((xy[:, 0] - self.origin[0]) / self.res).astype(np.int64)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.res).astype(np.int64)
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.zeros(len(xy), np.float32)
        out[inside] = self.edt[row[inside], col[inside]]
        return out

    def trace(self, p: np.ndarray, d: np.ndarray, s_min: np.ndarray) -> np.ndarray:
        """Parameter s (in units of ``d``) at which the rays p + s d first hit a wall (not before ``s_min``: the
        mirror's own wall) or the floor; inf for none (over the walls, or still grazing a wall after the trace)."""
        n = len(p)
        dz = d[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s_floor = np.where(dz < -1e-9, -p[:, 2] / dz, np.inf)
            s_top = np.where(dz > 1e-9, (WALL_HEIGHT - p[:, 2]) / dz, np.inf)
        s_end = np.minimum(s_floor, s_top)
        dxy = np.linalg.norm(d[:, :2], axis=1)
        hit = np.full(n, np.inf)
        s = np.zeros(n)
        alive = np.flatnonzero(dxy > 1e-6)
        for _ in range(TRACE_STEPS):  # sphere tracing on the walls' distance transform
            if not len(alive):
                break
            c = self._clearance(p[alive, :2] + s[alive, None] * d[alive, :2])
            done = (c <= self.res) & (s[alive] >= s_min[alive])
            hit[alive[done]] = s[alive[done]]
            alive, c = alive[~done], c[~done]
            s[alive] += np.maximum(c - self.res, 0.5 * self.res) / dxy[alive]
            alive = alive[s[alive] < s_end[alive]]
        out = hit.copy()
        ended = np.isinf(hit)
        ended[alive] = False
        out[ended] = s_floor[ended]  # reached the floor (inf: went up over the walls)
        out[alive] = np.inf
        return out

    def apply(self, depth: np.ndarray, pose_world: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
        """``depth`` (H, W planar metres, 0 = no return) as the camera at ``pose_world`` (world <- optical) sees it
        with the mirrors reflecting; a copy when a mirror is in view, else ``depth`` itself."""
        h, w = depth.shape
        R, o = pose_world[:3, :3], pose_world[:3, 3]
        out = depth
        for m in self.mirrors:
            c, nrm, al = np.array(m.centre), np.array(m.normal), np.array(m.along)
            if np.dot(o - c, nrm) <= 0.02:  # behind or in the mirror's plane
                continue
            box = self._pixel_box(m, R, o, fx, fy, cx, cy, w, h)
            if box is None:
                continue
            u0, u1, v0, v1 = box
            us, vs = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
            rays = np.stack([(us - cx) / fx, (vs - cy) / fy, np.ones_like(us, float)], axis=-1).reshape(-1, 3) @ R.T
            den = rays @ nrm
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(den < -1e-9, np.dot(c - o, nrm) / den, np.inf)
                p = o + rays * np.where(np.isfinite(t), t, 0.0)[:, None]
            a = (p - c) @ al
            sub = depth[v0:v1, u0:u1].reshape(-1)
            seen = np.isfinite(t) & (np.abs(a) <= m.half_width) & (p[:, 2] >= m.z0) & (p[:, 2] <= m.z1) & \
                (sub > 0) & (np.abs(sub - t) <= MATCH_TOL[0] + MATCH_TOL[1] * t)
            if not seen.any():
                continue
            idx = np.flatnonzero(seen)
            r = rays[idx]
            reflected = r - 2.0 * np.outer(r @ nrm, nrm)
            s_min = 0.1 / np.maximum(reflected @ nrm, 1e-6)  # no hit before 0.1 m out of the mirror's plane
            total = t[idx] + self.trace(p[idx], reflected, s_min)
            total[~np.isfinite(total) | (total > self.depth_max) | (total < self.depth_min)] = 0.0
            if out is depth:
                out = depth.copy()
            block = out[v0:v1, u0:u1].reshape(-1)
            block[idx] = total.astype(out.dtype)
            out[v0:v1, u0:u1] = block.reshape(v1 - v0, u1 - u0)
        return out

    @staticmethod
    def _pixel_box(m: Mirror, R, o, fx, fy, cx, cy, w, h):
        """The pixel rectangle (u0, u1, v0, v1) that holds the mirror's image; None when it is out of view."""
        c, al = np.array(m.centre), np.array(m.along)
        corners = np.array([c + s * m.half_width * al + np.array([0, 0, z - c[2]]) for s in (-1, 1) for z in (m.z0, m.z1)])
        cam = (corners - o) @ R  # optical frame (R is world <- optical)
        if np.all(cam[:, 2] <= 0.01):
            return None
        if np.any(cam[:, 2] <= 0.01):  # partly behind the camera: search the whole image
            return 0, w, 0, h
        u = fx * cam[:, 0] / cam[:, 2] + cx
        v = fy * cam[:, 1] / cam[:, 2] + cy
        u0, u1 = max(int(np.floor(u.min())) - 1, 0), min(int(np.ceil(u.max())) + 2, w)
        v0, v1 = max(int(np.floor(v.min())) - 1, 0), min(int(np.ceil(v.max())) + 2, h)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, u1, v0, v1


__all__ = ["Mirror", "GlassLeaf", "MirrorDepth", "plan_reflective", "add_reflective", "house_mirrors",
           "GLASS_GEOM_GROUP", "GLASS_LABEL", "MIRROR_LABEL", "N_GLASS_DOORS", "N_WALL_MIRRORS"]
