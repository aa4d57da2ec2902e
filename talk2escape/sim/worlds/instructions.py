"""English route instructions from a path and the landmarks along it (R2R-like and RxR-like styles).

The generator walks the dense reference path, splits it into the rooms it crosses, and describes each
part: the turn at each doorway (from the heading change), a salient landmark passed and on which side,
which door to take when several doors line the hallway (ordinal), the room entered by its most salient
object, and where to stop. R2R-like instructions have 2-4 sentences. RxR-like ones
(:func:`rxr_instruction`) are fine-grained: the start view, then in walking order every doorway walked
through, every turn inside a room, and the doorways and furniture passed with their side and the distance
since the last mention -- a landmark or a turn every couple of metres -- then the stop and the goal's side.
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
    if style == "rxr":
        return rxr_instruction(layout, pts, goal, start_yaw, rng, force_ordinal).text
    segs = room_segments(layout, pts)
    used: set[int] = {goal.uid}
    sentences: list[str] = []
    first_heading = _heading(pts, 0, True)
    start_turn = turn_phrase(first_heading - start_yaw)

    if len(segs) == 1:  # goal in the start room
        lm = landmarks_along(layout, segs[0], pts, used, k=1)
        first = f"{_cap(start_turn)} and walk toward the {describe(goal)}" if start_turn != "go straight" \
            else f"Walk straight toward the {describe(goal)}"
        if lm:
            first += f", passing the {describe(lm[0][0])} {lm[0][1]}"
        sentences.append(first + ".")
        sentences.append(f"Stop {rng.choice(PREPS)} the {describe(goal)}.")
        return " ".join(sentences)

    for k, seg in enumerate(segs):
        room = seg.room
        n_pts = seg.i1 - seg.i0 + 1
        lms = landmarks_along(layout, seg, pts, used, k=1)
        for f, _ in lms:
            used.add(f.uid)
        past = ""
        if lms:
            past = ", passing the " + " and the ".join(f"{describe(f)} {side}" for f, side in lms)
        if k == 0:
            verb = "walk out of" if n_pts > 4 else "leave"
            lead = _cap(start_turn) + " and " if start_turn != "go straight" else ""
            sentences.append(_cap(f"{lead}{verb} the {room.kind}{past}") + ".")
            continue
        prev = segs[k - 1]
        door = door_between(layout, prev.room.id, room.id, pts[seg.i0])
        turn = turn_phrase(transition_turn(layout, prev, seg, door, pts))
        if k < len(segs) - 1:
            s = f"{_cap(turn)} into the {room.kind}"
            if room.kind == "hallway":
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
        enter = f"{_cap(turn)}{ordinal} into {where}" if turn != "go straight" else f"Go straight{ordinal} into {where}"
        sentences.append(enter + ".")
        sentences.append(f"Stop {rng.choice(PREPS)} the {describe(goal)}.")

    return " ".join(_merge_to(sentences, 4))


def _meters(n: int) -> str:
    return "1 meter" if n == 1 else f"{n} meters"


def _merge_to(sentences: list[str], n: int) -> list[str]:
    """Join middle sentences with ', then' until there are at most n."""
    s = list(sentences)
    while len(s) > n and len(s) >= 3:
        a, b = s[1], s[2]
        s[1:3] = [a.rstrip(".") + ", then " + b[:1].lower() + b[1:]]
    return s


# ---- RxR-like: fine-grained, a landmark or a turn every few metres --------------------------------

RXR_LANDMARKS = SALIENCE + ["rug"]  # what an RxR-like instruction may name along the way
RXR_PASS_RADIUS = 2.2  # m from the path to an object's footprint for "pass the ..."
RXR_DOOR_RADIUS = 2.0  # m from the path to a doorway's centre for "pass the doorway to the ..."
RXR_MIN_SEP = 1.0  # m along the path between two optional mentions
RXR_MAX_GAP = 3.0  # m: a longer stretch without a mention gets one more landmark if the room has one
RXR_FILL_RADIUS = 3.5  # m: how far from the path that extra landmark may be


@dataclass(frozen=True)
class Mark:
    """One thing an RxR-like instruction names, where along the path (arc length, m) it is met.

    ``kind``: ``start`` (the start view's object, or the start room), ``landmark`` (a piece of furniture
    passed), ``doorway`` (a doorway passed, not taken), ``turn`` (a turn inside a room), ``door`` (the
    doorway walked through), ``goal``. ``uid``: the furniture or door uid (None for turns and a bare
    start). ``words``: the phrase of the text that names it.
    """

    at: float
    kind: str
    uid: int | None
    words: str

    def as_dict(self) -> dict:
        return {"at_m": round(self.at, 2), "kind": self.kind, "uid": self.uid, "words": self.words}


@dataclass
class RxrInstruction:
    text: str
    marks: list[Mark]


def _arc(pts: np.ndarray) -> np.ndarray:
    if len(pts) < 2:
        return np.zeros(len(pts))
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


def _rdp(pts: np.ndarray, tol: float = 0.12) -> list[int]:
    """Indices of the corners of the polyline (Ramer-Douglas-Peucker), first and last included."""
    keep = {0, len(pts) - 1}
    stack = [(0, len(pts) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        ab = pts[b] - pts[a]
        n = float(np.linalg.norm(ab))
        rel = pts[a + 1:b] - pts[a]
        d = np.abs(ab[0] * rel[:, 1] - ab[1] * rel[:, 0]) / n if n > 1e-9 else np.linalg.norm(rel, axis=1)
        j = int(np.argmax(d))
        if d[j] > tol:
            keep.add(a + 1 + j)
            stack += [(a, a + 1 + j), (a + 1 + j, b)]
    return sorted(keep)


def _rect_distance(pts: np.ndarray, f: Furniture) -> np.ndarray:
    x0, x1, y0, y1 = f.footprint_world
    dx = np.maximum(np.maximum(x0 - pts[:, 0], pts[:, 0] - x1), 0)
    dy = np.maximum(np.maximum(y0 - pts[:, 1], pts[:, 1] - y1), 0)
    return np.hypot(dx, dy)


def _passing_side(pts: np.ndarray, i: int, q: np.ndarray) -> str:
    """Side of q at the path's closest point i; "behind" (already passed) becomes left/right."""
    h = _heading(pts, i, True)
    side = side_of(h, pts[i], q)
    if side == "behind you":
        side = "on your left" if _wrap(_angle(q - pts[i]) - h) > 0 else "on your right"
    return side


def _rxr_turn(delta: float) -> str | None:
    d = math.degrees(_wrap(delta))
    a, side = abs(d), ("left" if d > 0 else "right")
    if a < 30:
        return None
    if a < 60:
        return f"turn slightly {side}"
    if a < 140:
        return f"turn {side}"
    return "turn around"


def _about(d: float) -> str:
    return "about " + _meters(max(1, int(round(d))))


@dataclass
class _Event:
    at: float  # arc length along the path (m)
    i: int  # index of the dense path point
    kind: str  # landmark | doorway | turn | door (walked through)
    uid: int | None = None
    words: str = ""  # the phrase naming it (a mark's words)
    side: str = ""  # landmark / doorway: "on your left", ..., "ahead of you"; "across" for a rug walked over
    turn: str = ""  # door: the turn phrase
    into: str = ""  # door: the room entered ("the kitchen with the white fridge")
    priority: float = 0.0  # lower is said first
    near: bool = True  # within RXR_PASS_RADIUS of the path (else only a gap filler)


def _door_events(layout: Layout, segs: list[Segment], pts: np.ndarray, arc: np.ndarray, goal: Furniture,
                 force_ordinal: bool) -> list[_Event]:
    out = []
    for k in range(1, len(segs)):
        prev, seg = segs[k - 1], segs[k]
        door = door_between(layout, prev.room.id, seg.room.id, pts[seg.i0])
        turn = turn_phrase(transition_turn(layout, prev, seg, door, pts))
        into = f"the {seg.room.kind}"
        if k == len(segs) - 1:
            sig = signature(layout, seg.room)
            if sig is not None and sig.uid != goal.uid:
                into += f" with the {describe(sig)}"
        if door is None:  # an open passage
            out.append(_Event(float(arc[seg.i0]), seg.i0, "door", None, into, turn=turn, into=into))
            continue
        words = f"the {door.colour} doorway"
        if prev.room.kind == "hallway" and seg.room.kind != "hallway":
            n, side, n_side = door_ordinal(layout, prev.room, door, pts, prev)
            if force_ordinal or n_side >= 2:
                words = f"the {ORDINALS[min(n, 5) - 1]} door on your {side}"
        # the crossing point: where the path is closest to the door's centre
        j0, j1 = max(0, seg.i0 - 4), min(len(pts) - 1, seg.i0 + 4)
        j = j0 + int(np.argmin(np.linalg.norm(pts[j0:j1 + 1] - np.array(door.position), axis=1)))
        out.append(_Event(float(arc[j]), j, "door", door.uid, words, turn=turn, into=into))
    return out


def _turn_events(pts: np.ndarray, arc: np.ndarray, doors: list[_Event]) -> list[_Event]:
    """Turns of more than 30 degrees inside rooms (one within 1 m of a doorway is the doorway's)."""
    out = []
    total = float(arc[-1])
    corners = _rdp(pts)
    for a, i, b in zip(corners[:-2], corners[1:-1], corners[2:]):
        words = _rxr_turn(_angle(pts[min(b, i + 4)] - pts[i]) - _angle(pts[i] - pts[max(a, i - 4)]))
        if words is None or any(abs(arc[i] - e.at) < 1.0 for e in doors):
            continue
        if arc[i] < 0.5 or total - arc[i] < 0.75:
            continue  # the start turn and the final approach are said anyway
        out.append(_Event(float(arc[i]), i, "turn", None, words))
    return out


def _passed_events(layout: Layout, segs: list[Segment], pts: np.ndarray, arc: np.ndarray, goal: Furniture,
                   crossed: list[int]) -> list[_Event]:
    """Doorways passed (not taken) and furniture within RXR_FILL_RADIUS of the path, at their closest point."""
    out = []
    last = len(pts) - 1
    for door in layout.doors:
        if door.uid in crossed:
            continue
        best = None
        for seg in segs:
            if seg.room.id in door.rooms:
                d = np.linalg.norm(pts[seg.i0:seg.i1 + 1] - np.array(door.position), axis=1)
                j = int(np.argmin(d))
                if d[j] <= RXR_DOOR_RADIUS and (best is None or d[j] < best[0]):
                    best = (float(d[j]), seg.i0 + j, seg.room.id)
        if best is None or best[1] in (0, last):
            continue
        _, i, here = best
        other = layout.room(door.rooms[0] if door.rooms[1] == here else door.rooms[1])
        out.append(_Event(float(arc[i]), i, "doorway", door.uid, f"the doorway to the {other.kind}",
                          _passing_side(pts, i, np.array(door.position)), priority=2.5))
    room_ids = [s.room.id for s in segs]
    for f in layout.furniture:
        if f.uid == goal.uid or f.label not in RXR_LANDMARKS or f.room not in room_ids:
            continue
        best = None
        for seg in segs:
            if seg.room.id == f.room:
                d = _rect_distance(pts[seg.i0:seg.i1 + 1], f)
                j = int(np.argmin(d))
                if best is None or d[j] < best[0]:
                    best = (float(d[j]), seg.i0 + j)
        if best is None or best[0] > RXR_FILL_RADIUS:
            continue
        dist, i = best
        side = "across" if f.label == "rug" and dist < 0.05 else _passing_side(pts, i, np.array([f.x, f.y]))
        out.append(_Event(float(arc[i]), i, "landmark", f.uid, f"the {describe(f)}", side,
                          priority=SALIENCE.index(f.label) if f.label in SALIENCE else len(SALIENCE),
                          near=dist <= RXR_PASS_RADIUS))
    return out


def _ahead_event(layout: Layout, pts: np.ndarray, arc: np.ndarray, i: int, goal: Furniture,
                 crossed: list[int], named: set[int]) -> _Event | None:
    """Something 1-8 m straight ahead of path point i, in its room: what to walk toward on a bare stretch
    (the goal first, then what was not named yet, then the most salient and nearest)."""
    room = layout.room_at(float(pts[i][0]), float(pts[i][1]))
    if room is None:
        return None
    h = _heading(pts, i, True)

    def dist(q) -> float:
        return float(np.hypot(q[0] - pts[i][0], q[1] - pts[i][1]))

    objs = [f for f in layout.furniture_in(room.id) if f.label in RXR_LANDMARKS and 1.0 < dist((f.x, f.y)) < 8.0
            and side_of(h, pts[i], np.array([f.x, f.y])) == "ahead of you"]
    if objs:
        f = min(objs, key=lambda f: (f.uid != goal.uid, f.uid in named,
                                     SALIENCE.index(f.label) if f.label in SALIENCE else 99, dist((f.x, f.y))))
        return _Event(float(arc[i]), i, "landmark", f.uid, f"the {describe(f)}", "ahead of you")
    doors = [d for d in layout.doors_of(room.id) if d.uid not in crossed and 1.0 < dist(d.position) < 8.0
             and side_of(h, pts[i], np.array(d.position)) == "ahead of you"]
    if doors:
        d = min(doors, key=lambda d: dist(d.position))
        other = layout.room(d.rooms[0] if d.rooms[1] == room.id else d.rooms[1])
        return _Event(float(arc[i]), i, "doorway", d.uid, f"the doorway to the {other.kind}", "ahead of you")
    return None


def _choose(cands: list[_Event], fixed: list[_Event], total: float, used: set[int]) -> list[_Event]:
    """The optional mentions: near ones by salience, each at least RXR_MIN_SEP from every other mention;
    then, while a stretch is longer than RXR_MAX_GAP, the candidate nearest its middle (near or not)."""
    chosen: list[_Event] = []
    taken = [0.0, total] + [e.at for e in fixed]

    def take(e: _Event) -> None:
        chosen.append(e)
        taken.append(e.at)
        if e.kind == "landmark":
            used.add(e.uid)

    for e in sorted(cands, key=lambda e: (e.priority, e.at)):
        if e.near and not (e.kind == "landmark" and e.uid in used) and all(abs(e.at - t) >= RXR_MIN_SEP for t in taken):
            take(e)
    for _ in range(8):
        ts = sorted(taken)
        gaps = sorted(((b - a, a, b) for a, b in zip(ts[:-1], ts[1:]) if b - a > RXR_MAX_GAP), reverse=True)
        added = False
        for _, a, b in gaps:
            pool = [e for e in cands if a + 0.5 <= e.at <= b - 0.5 and e not in chosen
                    and not (e.kind == "landmark" and e.uid in used)]
            if pool:
                take(min(pool, key=lambda e: (abs(e.at - (a + b) / 2), e.priority)))
                added = True
        if not added:
            break
    return chosen


def rxr_instruction(layout: Layout, pts: np.ndarray, goal: Furniture, start_yaw: float, rng: random.Random,
                    force_ordinal: bool = False) -> RxrInstruction:
    """A fine-grained RxR-like instruction for the dense path ``pts`` (N, 2) ending near ``goal``.

    It names, in walking order: the start room and what the start pose faces, every doorway walked
    through (with the turn and the room entered; the door ordinal along a hallway), every turn of more
    than 30 degrees inside a room, the doorways and furniture passed near the path (side, and distance
    since the last mention), so that no stretch longer than ``RXR_MAX_GAP`` goes unmentioned when the
    room has anything beside the path or ahead of it to name; then where to stop and on which side the
    goal is. Everything named is in the house along the path; the returned marks say where each mention
    is met (arc length along ``pts``).
    """
    pts = np.asarray(pts, dtype=float)
    arc = _arc(pts)
    total = float(arc[-1])
    segs = room_segments(layout, pts)
    doors = _door_events(layout, segs, pts, arc, goal, force_ordinal)
    crossed = [e.uid for e in doors if e.uid is not None]
    fixed = doors + _turn_events(pts, arc, doors)

    # the start view
    start_room = segs[0].room
    view = [f for f in layout.furniture_in(start_room.id) if f.label in SALIENCE and f.uid != goal.uid]
    ahead = [f for f in view if side_of(start_yaw, pts[0], np.array([f.x, f.y])) == "ahead of you"]
    near = [f for f in view if np.hypot(f.x - pts[0][0], f.y - pts[0][1]) < 3.0]
    opening = f"You are standing in the {start_room.kind}"
    start_mark = Mark(0.0, "start", None, f"the {start_room.kind}")
    used: set[int] = {goal.uid}
    if ahead or near:
        if ahead:
            f = min(ahead, key=lambda f: (SALIENCE.index(f.label), float(np.hypot(f.x - pts[0][0], f.y - pts[0][1]))))
            opening += f", facing the {describe(f)}"
        else:
            f = min(near, key=lambda f: SALIENCE.index(f.label))
            opening += f", with the {describe(f)} {side_of(start_yaw, pts[0], np.array([f.x, f.y]))}"
        start_mark = Mark(0.0, "start", f.uid, f"the {describe(f)}")
        used.add(f.uid)

    chosen = _choose(_passed_events(layout, segs, pts, arc, goal, crossed), fixed, total, used)
    # a bare stretch (nothing beside the path): what is ahead, halfway along it
    ts = sorted([0.0, total] + [e.at for e in fixed + chosen])
    named = set(used)
    for a, b in zip(ts[:-1], ts[1:]):
        if b - a > RXR_MAX_GAP:
            e = _ahead_event(layout, pts, arc, int(np.argmin(np.abs(arc - (a + b) / 2))), goal, crossed, named)
            if e is not None:
                chosen.append(e)
                named.add(e.uid)

    marks = [start_mark]
    clauses: list[str] = []
    start_turn = _rxr_turn(_heading(pts, 0, True) - start_yaw)
    lead = f"{start_turn}, then " if start_turn else ""
    last = 0.0
    said: dict[str, int | None] = {}
    toward: set[int | None] = set()
    for e in sorted(fixed + chosen, key=lambda e: (e.at, e.kind)):
        gap = e.at - last
        dist = _about(gap) if gap >= 0.75 else ""
        name = e.words
        if e.kind in ("landmark", "doorway") and said.setdefault(name, e.uid) != e.uid:
            name = "another " + name[len("the "):]  # the same words named something else before
        if e.kind == "door":
            if e.uid is None:
                s = f"{e.turn} into {e.into}"
                s = f"walk {dist} and {s}" if dist else s
            elif e.turn == "go straight":
                s = f"go straight through {name} into {e.into}"
                s = f"walk {dist} and {s}" if dist else s
            else:
                s = f"walk {dist} to {name} and {e.turn} through it into {e.into}" if dist \
                    else f"{e.turn} through {name} into {e.into}"
        elif e.kind == "turn":
            s = f"after {dist}, {e.words}" if dist else e.words
        elif e.side == "across":
            s = f"walk {dist} across {name}" if dist else f"walk across {name}"
        elif e.side == "ahead of you":
            again = "keep walking" if e.uid in toward else "walk"
            s = f"{again} {dist} toward {name}" if dist else f"head toward {name}"
            toward.add(e.uid)
        elif not dist:
            s = f"pass {name} {e.side}"
        else:
            s = [f"walk {dist} and pass {name} {e.side}", f"continue {dist}, passing {name} {e.side}",
                 f"keep going {dist} with {name} {e.side}"][rng.randrange(3)]
        clauses.append(_cap(lead + s) + ".")
        marks.append(Mark(e.at, e.kind, e.uid, e.words if e.kind == "turn" else name))
        lead = ""
        last = e.at
    goal_side = side_of(_heading(pts, len(pts) - 1, False), pts[-1], np.array([goal.x, goal.y]))
    stop = f"stop {rng.choice(PREPS)} the {describe(goal)}, which will be {goal_side}"
    if total - last >= 0.75:
        stop = f"walk {_about(total - last)} more and {stop}"
    clauses.append(_cap(lead + stop) + ".")
    marks.append(Mark(total, "goal", goal.uid, f"the {describe(goal)}"))
    return RxrInstruction(" ".join([opening + "."] + clauses), marks)
