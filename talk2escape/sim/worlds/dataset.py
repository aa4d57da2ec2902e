"""R2R-CE-format episodes generated from the procedural houses (ground truth: lives in the worlds layer).

Each episode: a start pose in one room, a goal next to a landmark (success radius 3 m), the shortest
path on the inflated occupancy grid as reference, and an instruction generated from that path.
Kinds (``info["kind"]``):

* ``normal``  -- start and goal in different rooms, geodesic distance within the preset's range;
* ``easy``    -- the goal landmark is in line of sight from the start, 4-8 m away, start facing it;
* ``aliased`` -- the goal is in the second of two look-alike bedrooms along the hallway: a landmark
  follower that takes the first "bedroom with the blue bed" goes wrong. ``info["aliased"] = True``,
  ``info["distractor_room"]`` and ``info["distractor_position"]`` (habitat frame) name the trap.

Everything is deterministic in (preset, scene seeds, episode count).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from talk2escape.config import RunConfig, WorldConfig
from talk2escape.navigation.episodes import (
    DEFAULT_DATASET,
    Episode,
    gt_path_for,
    ours_to_habitat,
    save_episodes,
    scene_id_for,
)
from talk2escape.navigation.geodesic import GeodesicMap, OccupancyGrid, line_of_sight, path_length, resample_path
from talk2escape.sim.worlds.house import generate_layout
from talk2escape.sim.worlds.instructions import generate_instruction, rxr_instruction
from talk2escape.sim.worlds.layout import Furniture, Layout
from talk2escape.sim.worlds.occupancy import geodesic_map, rasterize

GOAL_LABELS = ("bed", "sofa", "tv", "fridge", "bookshelf", "wardrobe", "plant", "table", "desk", "toilet",
               "bathtub", "sink", "counter", "lamp", "stove")
GT_STEP = 0.25  # m between gt locations, like VLN-CE's 0.25 m forward step
REF_SPACING = 2.5  # m, at most, between reference_path nodes


@dataclass(frozen=True)
class Preset:
    name: str
    style: str  # "r2r" | "rxr"
    min_dist: float
    max_dist: float
    easy_fraction: float = 0.15
    aliased_fraction: float = 0.25


PRESETS = {
    "r2r-like": Preset("r2r-like", "r2r", 6.0, 14.0),
    "rxr-like": Preset("rxr-like", "rxr", 10.0, 25.0, easy_fraction=0.0, aliased_fraction=0.2),
}


@dataclass
class SceneTools:
    layout: Layout
    gm: GeodesicMap
    sight: OccupancyGrid  # walls + tall furniture, not inflated: what blocks the view


def scene_tools(seed: int) -> SceneTools:
    layout = generate_layout(seed)
    tall = [f for f in layout.furniture if f.blocks and f.height >= 0.6]
    return SceneTools(layout, geodesic_map(layout), rasterize(layout, furniture=tall))


def approach_point(t: SceneTools, f: Furniture) -> np.ndarray | None:
    """A free, reachable point 0.3-0.9 m from the object's footprint, preferring its front."""
    grid = t.gm.grid
    x0, x1, y0, y1 = f.footprint_world
    r = 1.2
    cells = np.argwhere(grid.free)
    pts = grid.cell_to_world(cells)
    sel = (pts[:, 0] > x0 - r) & (pts[:, 0] < x1 + r) & (pts[:, 1] > y0 - r) & (pts[:, 1] < y1 + r)
    pts = pts[sel]
    if not len(pts):
        return None
    dx = np.maximum(np.maximum(x0 - pts[:, 0], pts[:, 0] - x1), 0)
    dy = np.maximum(np.maximum(y0 - pts[:, 1], pts[:, 1] - y1), 0)
    d = np.hypot(dx, dy)
    room = t.layout.room(f.room)
    inside = (pts[:, 0] > room.x0) & (pts[:, 0] < room.x1) & (pts[:, 1] > room.y0) & (pts[:, 1] < room.y1)
    ok = (d > 0.25) & (d < 0.9) & inside
    if not ok.any():
        return None
    fx, fy = f.forward
    front = np.array([f.x + fx * (f.hx + 0.6), f.y + fy * (f.hx + 0.6)])
    cand = pts[ok]
    score = np.linalg.norm(cand - front, axis=1)
    return cand[int(np.argmin(score))]


def _room_points(t: SceneTools, room_id: str) -> np.ndarray:
    room = t.layout.room(room_id)
    grid = t.gm.grid
    pts = grid.cell_to_world(np.argwhere(grid.free))
    m = 0.3
    sel = (pts[:, 0] > room.x0 + m) & (pts[:, 0] < room.x1 - m) & (pts[:, 1] > room.y0 + m) & (pts[:, 1] < room.y1 - m)
    return pts[sel]


def visible(t: SceneTools, p: np.ndarray, f: Furniture) -> bool:
    """Line of sight from p to the object's centre, through walls and tall furniture other than it."""
    occ = t.sight.occupied.copy()
    x0, x1, y0, y1 = f.footprint_world
    grid = t.sight
    lo = grid.world_to_cell([x0 - 0.05, y0 - 0.05])
    hi = grid.world_to_cell([x1 + 0.05, y1 + 0.05])
    occ[max(lo[0], 0):hi[0] + 1, max(lo[1], 0):hi[1] + 1] = False
    return line_of_sight(OccupancyGrid(occ, grid.origin, grid.resolution), p, [f.x, f.y])


def reference_nodes(path: np.ndarray) -> np.ndarray:
    """Corners of the string-pulled path, with segments longer than REF_SPACING subdivided."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / REF_SPACING)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * k / n)
    return np.array(out)


@dataclass
class _Draft:
    kind: str
    start: np.ndarray
    yaw: float
    goal: np.ndarray
    obj: Furniture
    path: np.ndarray
    geo: float
    info: dict[str, Any]


def _goal_objects(t: SceneTools) -> list[tuple[Furniture, np.ndarray]]:
    out = []
    for f in t.layout.furniture:
        if f.label in GOAL_LABELS:
            p = approach_point(t, f)
            if p is not None and t.gm.reachable(p, t.layout.spawn[:2]):
                out.append((f, p))
    return out


def _draft_normal(t: SceneTools, rng: random.Random, preset: Preset, goals) -> _Draft | None:
    rooms = [r.id for r in t.layout.rooms]
    for _ in range(60):
        f, g = goals[rng.randrange(len(goals))]
        sr = rng.choice([r for r in rooms if r != f.room])
        pts = _room_points(t, sr)
        if not len(pts):
            continue
        s = pts[rng.randrange(len(pts))]
        geo = t.gm.distance(s, g)
        if preset.min_dist <= geo <= preset.max_dist:
            return _Draft("normal", s, rng.uniform(-math.pi, math.pi), g, f, t.gm.path(s, g), geo, {})
    return None


def _draft_easy(t: SceneTools, rng: random.Random, goals) -> _Draft | None:
    for _ in range(80):
        f, g = goals[rng.randrange(len(goals))]
        pts = _room_points(t, f.room)
        if not len(pts):
            continue
        # also allow starts in the neighbouring rooms: a doorway view still counts
        s = pts[rng.randrange(len(pts))]
        d = float(np.hypot(s[0] - f.x, s[1] - f.y))
        if not 4.0 <= d <= 8.0 or not visible(t, s, f):
            continue
        geo = t.gm.distance(s, g)
        if not 3.5 <= geo <= 8.0:
            continue
        yaw = math.atan2(f.y - s[1], f.x - s[0]) + rng.uniform(-0.35, 0.35)
        return _Draft("easy", s, yaw, g, f, t.gm.path(s, g), geo, {"goal_visible_from_start": True})
    return None


def _draft_aliased(t: SceneTools, rng: random.Random, preset: Preset) -> _Draft | None:
    L = t.layout
    if not L.alias_pair:
        return None
    a, b = (L.room(r) for r in L.alias_pair)
    hall = next(r for r in L.rooms if r.kind == "hallway")
    door_a = next(d for d in L.doors if set(d.rooms) == {a.id, hall.id})
    door_b = next(d for d in L.doors if set(d.rooms) == {b.id, hall.id})
    # walking east from the living room, the first twin met is the distractor
    first, second = (a, b) if door_a.center < door_b.center else (b, a)
    trap_door = door_a if first is a else door_b
    pairs = {}
    for f in L.furniture_in(second.id):
        if f.label in ("bed", "wardrobe", "lamp"):
            twin = next((g for g in L.furniture_in(first.id) if g.label == f.label and
                         abs((g.x - first.x0) - (f.x - second.x0)) < 1e-3 and abs(g.y - f.y) < 1e-3), None)
            pairs[f.uid] = (f, twin)
    cands = [(f, tw) for f, tw in pairs.values() if tw is not None]
    if not cands:
        return None
    west_rooms = [r.id for r in L.rooms if r.kind in ("living room", "kitchen") or
                  (r.x1 <= trap_door.center and r.id not in L.alias_pair)]
    for _ in range(80):
        f, twin = cands[rng.randrange(len(cands))]
        g = approach_point(t, f)
        g_trap = approach_point(t, twin)
        if g is None or g_trap is None:
            continue
        pts = _room_points(t, rng.choice(west_rooms))
        if not len(pts):
            continue
        s = pts[rng.randrange(len(pts))]
        if s[0] > trap_door.center - 1.5:
            continue
        geo = t.gm.distance(s, g)
        if not preset.min_dist <= geo <= preset.max_dist + 4.0:
            continue
        path = t.gm.path(s, g)
        info = {"aliased": True, "distractor_room": first.id,
                "distractor_position": [float(c) for c in np.round(ours_to_habitat(g_trap), 4)],
                "distractor_geodesic_distance": round(t.gm.distance(s, g_trap), 4)}
        return _Draft("aliased", s, rng.uniform(-math.pi, math.pi), g, f, path, geo, info)
    return None


def scene_episodes(seed: int, n: int, preset: Preset, first_id: int, rng: random.Random,
                   n_easy: int | None = None, n_aliased: int | None = None) -> tuple[list[Episode], dict]:
    """``n`` episodes in house ``seed`` (ids from ``first_id``) and their gt entries."""
    t = scene_tools(seed)
    goals = _goal_objects(t)
    if not goals:
        raise RuntimeError(f"house seed {seed}: no reachable goal landmark")
    n_easy = round(n * preset.easy_fraction) if n_easy is None else n_easy
    n_aliased = (round(n * preset.aliased_fraction) if t.layout.alias_pair else 0) if n_aliased is None else n_aliased
    if not t.layout.alias_pair:
        n_aliased = 0
    plan = ["aliased"] * n_aliased + ["easy"] * n_easy
    plan += ["normal"] * max(0, n - len(plan))
    plan = plan[:n]
    episodes, gt = [], {}
    scene = scene_id_for("house", seed)
    for kind in plan:
        draft = None
        if kind == "aliased":
            draft = _draft_aliased(t, rng, preset)
        elif kind == "easy":
            draft = _draft_easy(t, rng, goals)
        if draft is None:
            draft = _draft_normal(t, rng, preset, goals)
        if draft is None:
            continue
        eid = first_id + len(episodes)
        dense = resample_path(draft.path, GT_STEP)
        marks = None
        if preset.style == "rxr":
            rxr = rxr_instruction(t.layout, dense, draft.obj, draft.yaw, rng, force_ordinal=draft.kind == "aliased")
            text, marks = rxr.text, [m.as_dict() for m in rxr.marks]
        else:
            text = generate_instruction(t.layout, dense, draft.obj, draft.yaw, preset.style, rng,
                                        force_ordinal=draft.kind == "aliased")
        start_room = t.layout.room_at(*draft.start)
        info = {
            "kind": draft.kind,
            "aliased": draft.kind == "aliased",
            "preset": preset.name,
            "goal_object": {"uid": draft.obj.uid, "label": draft.obj.label, "colour": draft.obj.colour,
                            "room": draft.obj.room},
            "start_room": start_room.id if start_room else None,
            "euclidean_distance": round(float(np.linalg.norm(draft.goal - draft.start)), 4),
            "path_length": round(path_length(draft.path), 4),
            **draft.info,
        }
        if marks is not None:
            info["words"] = len(text.split())
            info["mentions"] = marks
        ep = Episode.from_ours(eid, scene, draft.start, draft.yaw, draft.goal, reference_nodes(draft.path), text,
                               draft.geo, info=info)
        episodes.append(ep)
        gt[str(eid)] = {
            "locations": [[float(c) + 0.0 for c in np.round(ours_to_habitat(p), 4)] for p in dense],
            "forward_steps": len(dense) - 1,
        }
    return episodes, gt


def house_episodes(preset: Preset, seed: int, n: int, first_id: int, n_easy: int | None = None,
                   n_aliased: int | None = None) -> tuple[list[Episode], dict]:
    """The ``n`` episodes :func:`build_dataset` makes in house ``seed``: they depend only on the preset, the
    seed and ``n`` (``first_id`` only numbers them), so any slice of a split can be regenerated alone."""
    rng = random.Random(f"talk2escape-episodes-{preset.name}-{seed}-{n}")
    return scene_episodes(seed, n, preset, first_id, rng, n_easy, n_aliased)


def instruction_stats(episodes: Sequence[Episode]) -> dict[str, float]:
    """Length of instructions and paths: mean words (whitespace-separated), mean reference path length
    (``info.path_length``, else the geodesic distance) and words per metre (total words / total metres)."""
    if not episodes:
        raise ValueError("no episodes")
    words = [len(e.text.split()) for e in episodes]
    metres = [float(e.info.get("path_length", e.geodesic_distance or 0.0)) for e in episodes]
    return {"episodes": len(episodes), "words_mean": round(float(np.mean(words)), 1), "words_min": min(words),
            "words_max": max(words), "path_length_mean": round(float(np.mean(metres)), 2),
            "words_per_metre": round(sum(words) / max(sum(metres), 1e-9), 2)}


def build_dataset(out: str | Path, preset: str = "r2r-like", scenes: Sequence[int] = (0, 1, 2),
                  episodes: int = 20, split: str = "val_unseen", n_easy: int | None = None,
                  n_aliased: int | None = None, config: RunConfig | None = None) -> Path:
    """Write ``<out>/<split>.json.gz``, its ``_gt`` file and ``config.yaml``; returns the episode file."""
    if preset not in PRESETS:
        raise ValueError(f"preset {preset!r}: expected one of {', '.join(PRESETS)}")
    if episodes < 1 or not scenes:
        raise ValueError("need at least one scene and one episode")
    p = PRESETS[preset]
    scenes = list(scenes)
    per = [episodes // len(scenes) + (1 if i < episodes % len(scenes) else 0) for i in range(len(scenes))]
    all_eps, all_gt = [], {}
    for seed, n in zip(scenes, per):
        if n == 0:
            continue
        eps, gt = house_episodes(p, seed, n, len(all_eps) + 1, n_easy, n_aliased)
        all_eps += eps
        all_gt.update(gt)
    out = Path(out)
    path = save_episodes(out / f"{split}.json.gz", all_eps, gt=all_gt)
    cfg = config or RunConfig()
    cfg.model_copy(update={"world": WorldConfig(name="house", seed=scenes[0])}).save(out)
    return path


DEFAULT_SCENES = (0, 1, 3)


def build_default(out: str | Path) -> Path:
    """The small default dataset: 3 houses, 16 R2R-like episodes (4 aliased, 3 easy, 9 normal)."""
    p = PRESETS["r2r-like"]
    all_eps, all_gt = [], {}
    for seed, (n, n_easy, n_aliased) in zip(DEFAULT_SCENES, ((6, 1, 2), (5, 1, 2), (5, 1, 0))):
        rng = random.Random(f"talk2escape-default-{seed}")
        eps, gt = scene_episodes(seed, n, p, len(all_eps) + 1, rng, n_easy, n_aliased)
        all_eps += eps
        all_gt.update(gt)
    out = Path(out)
    path = save_episodes(out / "default.json.gz", all_eps, gt=all_gt)
    RunConfig(world=WorldConfig(name="house", seed=DEFAULT_SCENES[0])).save(out)
    return path


def default_dataset(regenerate: bool = False) -> Path:
    """Path of the shipped default dataset (``talk2escape/assets/episodes/default/default.json.gz``).

    It is generated deterministically by :func:`build_default`; ``regenerate=True`` (or a missing file)
    rebuilds it in place.
    """
    if regenerate or not DEFAULT_DATASET.exists() or not gt_path_for(DEFAULT_DATASET).exists():
        build_default(DEFAULT_DATASET.parent)
    return DEFAULT_DATASET
