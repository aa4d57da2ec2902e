"""What the offline stand-in reads from a GTA-style prompt, and how it uses the map.

From the prompt only: the map block's candidate waypoints (number, distance, walking distance, bearing from the
robot's front, the size of the opening, the view that marks it), the objects it has placed, whether the robot has
come back to a place (a loop), and any refusal of its previous answer ("candidate C5 is unreachable on the map").
Its own rules (``offline_agent.py``) still follow the instruction; the map changes how it explores: when no view's
open floor leads to new ground it takes a candidate -- new ground first, on the side the sentence names, toward the
guide's goal when there is one, nearer before farther -- and says what it expects there (the counterfactual).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

from talk2escape.navigation.mllm.prompt import Prompt, TextBlock
from talk2escape.navigation.offline_reading import ROOM_SIGNS, normalise_word

_CANDIDATE_RE = re.compile(r"^- C(\d+): ([0-9.]+) m (\S+) \(bearing ([+-]?[0-9.]+) degrees\)"
                           r"(?:, ([0-9.]+) m walking)?, opening ([0-9.]+) m2(?:, marked in view (\d+))?", re.M)
_PLACE_RE = re.compile(r"^- P(\d+): \((-?[0-9.]+), (-?[0-9.]+)\)", re.M)
_LOOP_RE = re.compile(r"you have come back to a place you had left")
_REFUSED_CANDIDATE_RE = re.compile(r"(?:candidate C|no candidate C)(\d+)")
_REFUSED_POINT_RE = re.compile(r"the point in view (\d+) is (\w+) on the map")
_OBJECT_RE = re.compile(r"^- ([\w ]+?) at \((-?[0-9.]+), (-?[0-9.]+)\): ([0-9.]+) m (\S+) "
                        r"\(bearing ([+-]?[0-9.]+) degrees\), last seen at step (\d+)", re.M)
_CANDIDATE_WALK_RE = re.compile(r"Walked toward candidate C(\d+)\b.*?travelled ([0-9.]+) m.*Stopped")
TRAVELLED_RE = re.compile(r"travelled ([0-9.]+) m")
ROOM_RADIUS_M = 4.0  # a room's marks this near an object: the object stands in that room (rooms are a few metres)


@dataclass(frozen=True)
class Candidate:
    id: int
    distance_m: float
    side: str
    bearing_deg: float  # from the robot's front, left positive
    path_m: float | None
    area_m2: float
    view: int | None


@dataclass(frozen=True)
class ListedObject:
    """An object of the map block's list, as read from the prompt."""

    name: str
    xy: tuple[float, float]  # in the map's frame (the same as the places')
    distance_m: float
    side: str
    bearing_deg: float  # from the robot's front, left positive
    last_step: int


@dataclass(frozen=True)
class MapReading:
    candidates: tuple[Candidate, ...]
    places: tuple[tuple[int, float, float], ...]  # visited places (id, x, y), oldest first
    loop: bool
    refused_candidates: frozenset[int]
    refused_point: bool
    refused_reason: str | None = None  # why the point was refused ("occupied", "blocked", ...)
    refused_view: int | None = None  # the view whose point was refused
    objects: tuple[ListedObject, ...] = ()  # the recognised objects the map has placed, nearest first


def read_map(prompt: Prompt, map_text: str) -> MapReading | None:
    """The GTA map block's contents and the refusals of the re-ask blocks; None without a GTA map."""
    if not map_text or "Candidate waypoints" not in map_text:
        return None
    cands = tuple(Candidate(int(m.group(1)), float(m.group(2)), m.group(3), float(m.group(4)),
                            float(m.group(5)) if m.group(5) else None, float(m.group(6)),
                            int(m.group(7)) if m.group(7) else None)
                  for m in _CANDIDATE_RE.finditer(map_text))
    refused, point, reason, view = set(), False, None, None
    for b in prompt.blocks:
        if isinstance(b, TextBlock) and b.text.startswith("Your previous answer was invalid"):
            refused.update(int(x) for x in _REFUSED_CANDIDATE_RE.findall(b.text))
            m = _REFUSED_POINT_RE.search(b.text)
            if m:
                point, reason, view = True, m.group(2), int(m.group(1))
    places = tuple((int(m.group(1)), float(m.group(2)), float(m.group(3))) for m in _PLACE_RE.finditer(map_text))
    objects = tuple(ListedObject(m.group(1), (float(m.group(2)), float(m.group(3))), float(m.group(4)), m.group(5),
                                 float(m.group(6)), int(m.group(7))) for m in _OBJECT_RE.finditer(map_text))
    return MapReading(cands, places, bool(_LOOP_RE.search(map_text)), frozenset(refused), point, reason, view,
                      objects)


def failed_candidates(history: list[str], min_m: float = 0.5) -> frozenset[int]:
    """Candidates my history says I walked toward and was stopped short of, under ``min_m`` along: the map offers
    them again (their frontier is still unexplored), but the way there is shut for the robot."""
    return frozenset(int(m.group(1)) for m in map(_CANDIDATE_WALK_RE.search, history)
                     if m and float(m.group(2)) < min_m)


def remember_objects(mapped: list, reading: MapReading, merge_m: float = 1.0) -> None:
    """Keep every object the map's list has shown me (the list names only the nearest), merged by name within
    ``merge_m``, at its latest place."""
    for o in reading.objects:
        name = normalise_word(o.name)
        same = next((m for m in mapped if m[0] == name and math.dist((m[1], m[2]), o.xy) < merge_m), None)
        if same is None:
            mapped.append([name, o.xy[0], o.xy[1]])
        else:
            same[1], same[2] = o.xy


def room_marks(plan: list, kind: str) -> tuple[str, ...]:
    """What marks the instruction's room of this kind: the furniture the instruction names it by ("the living room
    with the teal sofa") when that is one of the kind's marks, else all of them (a tv also stands in bedrooms)."""
    named = tuple(w for s in plan if s.room == kind for w in s.landmarks if w in ROOM_SIGNS.get(kind, ()))
    return named or ROOM_SIGNS.get(kind, ())


def in_room(mapped: list, goal_label: str, room_marks: tuple[str, ...]) -> tuple[list, list] | None:
    """(goal-named objects near the instruction's room's marks, the marks) from what my map has shown me; None when
    it has shown me none of the marks (a sofa for the living room)."""
    marks = [(m[1], m[2]) for m in mapped if m[0] in room_marks]
    if not marks:
        return None
    goals = [(m[1], m[2]) for m in mapped if m[0] == goal_label
             and any(math.dist((m[1], m[2]), k) <= ROOM_RADIUS_M for k in marks)]
    return goals, marks


def room_elsewhere(mapped: list, here: tuple[float, float], goal_label: str,
                   room_marks: tuple[str, ...]) -> tuple[float, float] | None:
    """Standing at an object named like the goal: is it a look-alike by my map? Yes when the map has shown me marks
    of the instruction's room but none within :data:`ROOM_RADIUS_M` of here. Then where to go: the nearest
    goal-named object among those marks, else the nearest mark. None: no such knowledge (no marks, or some near)."""
    known = in_room(mapped, goal_label, room_marks)
    if known is None or any(math.dist(k, here) <= ROOM_RADIUS_M for k in known[1]):
        return None
    return min(known[0] or known[1], key=lambda p: math.dist(p, here))


def without_candidates(reading: MapReading, ids: frozenset[int]) -> MapReading:
    """The reading with ``ids`` counted as refused (never chosen again)."""
    return dataclasses.replace(reading, refused_candidates=reading.refused_candidates | ids) if ids else reading


def backtrack(reading: MapReading, here: tuple[float, float], trail: list[tuple[float, float]],
              min_m: float = 2.0) -> dict | None:
    """Stuck (walks that get nowhere): go back to the last place of my own trail at least ``min_m`` from here that
    the map knows (a visited node), the way I came in. None when there is none."""
    for x, y in reversed(trail):
        if math.dist((x, y), here) < min_m:
            continue
        node = min(reading.places, key=lambda p: math.dist((p[1], p[2]), (x, y)), default=None)
        if node is not None and math.dist((node[1], node[2]), (x, y)) < 1.0 and node[0] not in reading.refused_candidates:
            d = math.dist((node[1], node[2]), here)
            return {"reasoning": f"My last walks got nowhere; going back to P{node[0]}, {d:.1f} m away, where I "
                                 "came from.", "counterfactual": f"P{node[0]}: back where I was, with the way on open.",
                    "candidate": node[0]}
    return None


def choose_candidate(reading: MapReading, *, side: str | None, goal_bearing_deg: float | None,
                     visited_bearings: list[float], why: str) -> dict | None:
    """The candidate to explore toward (an answer dict), or None when none is left.

    ``visited_bearings``: bearings (from the robot's front, degrees) of places already visited nearby, so that
    openings back the way it came score lower; after a loop, those count double."""
    best, best_score = None, -math.inf
    for c in reading.candidates:
        if c.id in reading.refused_candidates:
            continue
        walk = c.path_m if c.path_m is not None else c.distance_m
        score = 4.0 * min(c.area_m2, 2.0) - 0.6 * walk
        if side in ("left", "right"):
            want = 90.0 if side == "left" else -90.0
            score += 6.0 * math.cos(math.radians(c.bearing_deg - want))
        else:
            score += 2.0 * math.cos(math.radians(c.bearing_deg))  # on ahead rather than back
        if goal_bearing_deg is not None:
            score += 10.0 * math.cos(math.radians(c.bearing_deg - goal_bearing_deg))
        back = sum(max(0.0, math.cos(math.radians(c.bearing_deg - b))) for b in visited_bearings)
        score -= (8.0 if reading.loop else 4.0) * min(back, 1.5)
        if score > best_score:
            best, best_score = c, score
    if best is None:
        return None
    others = sorted((c for c in reading.candidates if c.id != best.id and c.id not in reading.refused_candidates),
                    key=lambda c: c.distance_m)[:2]
    counter = [f"C{best.id}: the opening {best.distance_m:.1f} m {best.side}, into space I have not seen"]
    counter += [f"C{c.id}: {c.distance_m:.1f} m {c.side}" + (", back toward where I have been"
                                                              if c.side.startswith("behind") else "") for c in others]
    return {"reasoning": f"{why} Taking candidate C{best.id}, {best.distance_m:.1f} m {best.side}.",
            "counterfactual": "; ".join(counter) + ".", "candidate": best.id}
