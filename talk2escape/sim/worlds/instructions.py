"""English route instructions from a path and the landmarks along it (R2R-like and RxR-like styles).

The generator walks the dense reference path, splits it into the rooms it crosses, and describes each
part: the turn at each doorway (from the heading change), a salient landmark passed and on which side,
which door to take when several doors line the hallway (ordinal), the room entered by its most salient
object, and where to stop. R2R-like instructions have 2-4 sentences; RxR-like ones describe the start
view, distances and more landmarks per room.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np

from talk2escape.sim.worlds.layout import Door, Furniture, Layout, Room

# most salient first; labels never used as landmarks are absent
SALIENCE = ["sofa", "bed", "tv", "fridge", "bookshelf", "wardrobe", "bathtub", "desk", "toilet", "plant",
            "table", "counter", "painting", "lamp", "sink", "stove", "cabinet", "mirror", "nightstand"]
ROOM_SIGNATURE = {"bedroom": ["bed", "wardrobe", "lamp"], "kitchen": ["fridge", "counter", "stove"],
                  "bathroom": ["toilet", "bathtub", "sink"], "office": ["desk", "bookshelf"],
                  "living room": ["sofa", "tv", "bookshelf"], "hallway": ["painting", "plant"]}
ORDINALS = ["first", "second", "third", "fourth", "fifth"]


def describe(f: Furniture) -> str:
    if f.label == "plant":
        return f"plant in the {f.colour} pot"
    if f.label in ("tv", "mirror", "stove"):  # always black / silver: the colour adds nothing
        return {"tv": "TV", "mirror": "mirror", "stove": "stove"}[f.label]
    return f.description


def _angle(v: np.ndarray) -> float:
    return math.atan2(v[1], v[0])


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def turn_phrase(delta: float) -> str:
    d = math.degrees(_wrap(delta))
    if abs(d) < 35:
        return "go straight"
    if abs(d) > 145:
        return "turn around"
    return "turn left" if d > 0 else "turn right"


def side_of(heading: float, p: np.ndarray, q: np.ndarray) -> str:
    """Where q lies seen from p facing ``heading``: ahead / behind / on your left / on your right."""
    rel = math.degrees(_wrap(_angle(q - p) - heading))
    if abs(rel) < 30:
        return "ahead of you"
    if abs(rel) > 150:
        return "behind you"
    return "on your left" if rel > 0 else "on your right"


@dataclass
class Segment:
    room: Room
    i0: int
    i1: int  # inclusive


def room_segments(layout: Layout, pts: np.ndarray) -> list[Segment]:
    ids = []
    for p in pts:
        r = layout.room_at(float(p[0]), float(p[1]))
        ids.append(r.id if r else (ids[-1] if ids else layout.rooms[0].id))
    segs: list[Segment] = []
    for i, rid in enumerate(ids):
        if segs and segs[-1].room.id == rid:
            segs[-1].i1 = i
        else:
            segs.append(Segment(layout.room(rid), i, i))
    # drop blips (a path clipping a doorway corner) by merging them into the previous segment
    out: list[Segment] = []
    for s in segs:
        if out and s.i1 - s.i0 < 2 and s is not segs[-1]:
            out[-1].i1 = s.i1
        elif out and out[-1].room.id == s.room.id:
            out[-1].i1 = s.i1
        else:
            out.append(s)
    return out


def _heading(pts: np.ndarray, i: int, forward: bool, win: int = 5) -> float:
    j = min(len(pts) - 1, i + win) if forward else max(0, i - win)
    a, b = (pts[i], pts[j]) if forward else (pts[j], pts[i])
    if np.linalg.norm(b - a) < 1e-6:
        b = pts[min(len(pts) - 1, i + 1)]
        a = pts[max(0, i - 1)]
    return _angle(b - a)


def landmarks_along(layout: Layout, seg: Segment, pts: np.ndarray, exclude: set[int], max_dist: float = 2.2,
                    k: int = 1) -> list[tuple[Furniture, str]]:
    """Up to k salient objects of the segment's room near its part of the path, with their side."""
    cands = []
    sub = pts[seg.i0:seg.i1 + 1]
    for f in layout.furniture_in(seg.room.id):
        if f.label not in SALIENCE or f.uid in exclude:
            continue
        d = np.linalg.norm(sub - [f.x, f.y], axis=1)
        j = int(np.argmin(d))
        if d[j] > max_dist:
            continue
        i = seg.i0 + j
        side = side_of(_heading(pts, i, True), pts[i], np.array([f.x, f.y]))
        if side == "behind you":  # passed at its closest point: say which side it was on
            rel = _wrap(_angle(np.array([f.x, f.y]) - pts[i]) - _heading(pts, i, True))
            side = "on your left" if rel > 0 else "on your right"
        cands.append((SALIENCE.index(f.label), float(d[j]), f, side))
    cands.sort(key=lambda c: (c[0], c[1]))
    # one mention per label: "the chair" twice is confusing
    seen: set[str] = set()
    out = []
    for _, _, f, side in cands:
        if f.label in seen:
            continue
        seen.add(f.label)
        out.append((f, side))
        if len(out) == k:
            break
    return out


def signature(layout: Layout, room: Room) -> Furniture | None:
    objs = layout.furniture_in(room.id)
    for label in ROOM_SIGNATURE.get(room.kind, []):
        for f in objs:
            if f.label == label:
                return f
    return None


def door_between(layout: Layout, a: str, b: str, near: np.ndarray) -> Door | None:
    ds = [d for d in layout.doors if set(d.rooms) == {a, b}]
    if not ds:
        return None
    return min(ds, key=lambda d: float(np.hypot(d.position[0] - near[0], d.position[1] - near[1])))


def _hall_direction(hall: Room, pts: np.ndarray, seg: Segment) -> float:
    """Walking direction along the hallway's long axis during ``seg``."""
    d = pts[seg.i1] - pts[seg.i0]
    if (hall.x1 - hall.x0) >= (hall.y1 - hall.y0):
        return 0.0 if d[0] >= 0 else math.pi
    return math.pi / 2 if d[1] >= 0 else -math.pi / 2


def _door_normal(door: Door, into: Room) -> float:
    """Heading that crosses ``door`` into room ``into``."""
    cx, cy = into.centre
    if door.axis == "x":
        return math.pi / 2 if cy > door.line else -math.pi / 2
    return 0.0 if cx > door.line else math.pi


def transition_turn(layout: Layout, prev: Segment, seg: Segment, door: Door | None, pts: np.ndarray) -> float:
    """Signed heading change at the passage from ``prev`` into ``seg`` (hallways use their axis)."""
    if door is None:
        return _heading(pts, seg.i0, True, 6) - _heading(pts, seg.i0, False, 6)
    normal = _door_normal(door, seg.room)
    if prev.room.kind == "hallway":
        before = _hall_direction(prev.room, pts, prev)
    else:
        before = normal
    if seg.room.kind == "hallway":
        if np.linalg.norm(pts[seg.i1] - pts[seg.i0]) < 1.0:
            after = normal  # straight across
        else:
            after = _hall_direction(seg.room, pts, seg)
    elif prev.room.kind == "hallway":
        after = normal
    else:
        after = _heading(pts, min(len(pts) - 1, seg.i0 + 2), True, 6)
    return after - before


def door_ordinal(layout: Layout, hall: Room, target: Door, pts: np.ndarray, seg: Segment) -> tuple[int, str, int]:
    """(ordinal, side, doors on that side ahead) of ``target`` among the hallway doors on its wall that
    the walker meets from where they entered the hallway."""
    p0 = pts[seg.i0]
    heading = _hall_direction(hall, pts, seg)
    w = np.array([math.cos(heading), math.sin(heading)])
    tpos = np.array(target.position)
    rel = tpos - np.array(hall.centre)
    side = "left" if (w[0] * rel[1] - w[1] * rel[0]) > 0 else "right"
    along_t = float(np.dot(tpos - p0, w))
    count = total = 0
    for d in layout.doors:
        if hall.id not in d.rooms or d.axis != target.axis or abs(d.line - target.line) > 1e-6:
            continue
        along = float(np.dot(np.array(d.position) - p0, w))
        if along > -0.3:
            total += 1
            if along < along_t - 0.3:
                count += 1
    return count + 1, side, total


def _cap(s: str) -> str:
    return s[:1].upper() + s[1:]


PREPS = ["next to", "in front of", "beside", "by"]


def generate_instruction(layout: Layout, pts: np.ndarray, goal: Furniture, start_yaw: float, style: str,
                         rng: random.Random, force_ordinal: bool = False) -> str:
    """Instruction text for the dense path ``pts`` (N, 2) ending near ``goal``."""
    segs = room_segments(layout, pts)
    used: set[int] = {goal.uid}
    sentences: list[str] = []
    goal_xy = np.array([goal.x, goal.y])
    end_heading = _heading(pts, len(pts) - 1, False)
    goal_side = side_of(end_heading, pts[-1], goal_xy)
    first_heading = _heading(pts, 0, True)
    start_turn = turn_phrase(first_heading - start_yaw)
    rxr = style == "rxr"

    if rxr:
        ahead = [f for f in layout.furniture_in(segs[0].room.id) if f.label in SALIENCE and
                 side_of(start_yaw, pts[0], np.array([f.x, f.y])) == "ahead of you"]
        opening = f"You are standing in the {segs[0].room.kind}"
        if ahead:
            f = min(ahead, key=lambda f: SALIENCE.index(f.label))
            opening += f", facing the {describe(f)}"
            used.add(f.uid)
        sentences.append(opening + ".")

    if len(segs) == 1:  # goal in the start room
        lm = landmarks_along(layout, segs[0], pts, used, k=1)
        first = f"{_cap(start_turn)} and walk toward the {describe(goal)}" if start_turn != "go straight" \
            else f"Walk straight toward the {describe(goal)}"
        if lm:
            first += f", passing the {describe(lm[0][0])} {lm[0][1]}"
        sentences.append(first + ".")
        sentences.append(f"Stop {rng.choice(PREPS)} the {describe(goal)}.")
        if rxr:
            sentences.append(f"The {describe(goal)} should be {goal_side} when you stop.")
        return " ".join(sentences)

    for k, seg in enumerate(segs):
        room = seg.room
        n_pts = seg.i1 - seg.i0 + 1
        dist = max(1, int(round(n_pts * _step(pts))))
        lms = landmarks_along(layout, seg, pts, used, k=2 if rxr else 1)
        for f, _ in lms:
            used.add(f.uid)
        past = ""
        if lms:
            past = ", passing the " + " and the ".join(f"{describe(f)} {side}" for f, side in lms)
        if k == 0:
            verb = "walk out of" if n_pts > 4 else "leave"
            lead = _cap(start_turn) + " and " if start_turn != "go straight" else ""
            s = f"{lead}{verb} the {room.kind}{past}"
            if rxr:
                s = f"{lead}walk about {_meters(dist)} through the {room.kind}{past}, and leave it"
            sentences.append(_cap(s) + ".")
            continue
        prev = segs[k - 1]
        door = door_between(layout, prev.room.id, room.id, pts[seg.i0])
        turn = turn_phrase(transition_turn(layout, prev, seg, door, pts))
        door_words = ""
        if rxr and door is not None:
            door_words = f" through the {door.colour} doorway"
        is_last = k == len(segs) - 1
        if not is_last:
            s = f"{_cap(turn)}{door_words} into the {room.kind}"
            if room.kind == "hallway" and rxr:
                s += f" and walk about {_meters(dist)} down it"
            elif room.kind == "hallway":
                s += " and walk down it"
            sentences.append(s + past + ".")
            continue
        # entering the goal room
        sig = signature(layout, room)
        where = f"the {room.kind}"
        if sig is not None and sig.uid != goal.uid:
            where += f" with the {describe(sig)}"
        ordinal = ""
        if door is not None and prev.room.kind == "hallway":
            n, side, total = door_ordinal(layout, prev.room, door, pts, prev)
            if force_ordinal or total >= 2:
                ordinal = f" through the {ORDINALS[min(n, 5) - 1]} door on your {side}"
        enter = f"{_cap(turn)}{ordinal or door_words} into {where}" if turn != "go straight" \
            else f"Go straight{ordinal or door_words} into {where}"
        sentences.append(enter + ".")
        stop = f"Stop {rng.choice(PREPS)} the {describe(goal)}"
        if rxr:
            inside = landmarks_along(layout, seg, pts, used, k=1)
            if inside:
                stop = f"Walk past the {describe(inside[0][0])} {inside[0][1]} and stop {rng.choice(PREPS)} the " \
                       f"{describe(goal)}, which will be {goal_side}"
        sentences.append(stop + ".")

    if not rxr:
        sentences = _merge_to(sentences, 4)
    return " ".join(sentences)


def _meters(n: int) -> str:
    return "1 meter" if n == 1 else f"{n} meters"


def _step(pts: np.ndarray) -> float:
    if len(pts) < 2:
        return 0.25
    return float(np.mean(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def _merge_to(sentences: list[str], n: int) -> list[str]:
    """Join middle sentences with ', then' until there are at most n."""
    s = list(sentences)
    while len(s) > n and len(s) >= 3:
        a, b = s[1], s[2]
        s[1:3] = [a.rstrip(".") + ", then " + b[:1].lower() + b[1:]]
    return s
