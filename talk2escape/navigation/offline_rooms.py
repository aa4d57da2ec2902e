"""The room part of :class:`~talk2escape.navigation.offline_agent.OfflineMllm` (a mixin, as the door rules are):
what kind of room the robot stands in by the marks its views show, which room the instruction goes into, and
whether the robot is in it or in a room of another kind. From the prompt only: the views' recognised objects and
the instruction's sentences."""

from __future__ import annotations

import math
import re

from talk2escape.navigation.offline_reading import ROOM_SIGNS, Memory, normalise_word, u_angle

_START_ROOM_RE = re.compile(r"\b(?:out of|leave|exit) the (living room|bedroom|kitchen|bathroom|office|hallway)\b")
ONE_PER_HOUSE = ("kitchen", "living room")  # rooms a house has one of (common sense); bedrooms, bathrooms repeat
_LATER_DOOR_RE = re.compile(r"\b(?:second|third|fourth|fifth|last) door\b")


class RoomRules:
    """Rooms by their marks (a mixin: it uses the agent's ``_ahead``)."""

    def _room_signs(self, mem: Memory, views) -> dict[str, float]:
        """Kinds of room whose marks (a toilet, a bed) are around me: kind -> summed share of the views, counted
        when the marks are in two views or one fills a fifth of a view (a room seen through its door from the
        hallway shows its marks in one view, framed small). Marks lying where I already found a wrong room
        (seen back through its door) do not count."""
        out: dict[str, float] = {}
        where: dict[str, set[int]] = {}
        biggest: dict[str, float] = {}
        for h, lst in views.items():
            for s in lst:
                name = normalise_word(s.name)
                kind = next((k for k, signs in ROOM_SIGNS.items() if name in signs), None)
                if kind is None or s.percent < 2:
                    continue
                if mem.rejected and any(math.dist(self._ahead(mem, math.radians(h) + u_angle(s.u), d), q) < 1.5
                                        for d in (1.5, 3.0) for q in mem.rejected):
                    continue
                out[kind] = out.get(kind, 0.0) + s.percent
                where.setdefault(kind, set()).add(h)
                biggest[kind] = max(biggest.get(kind, 0.0), s.percent)
        return {k: v for k, v in out.items() if len(where[k]) >= 2 or biggest[k] >= 20.0}

    def _target_room(self, mem: Memory) -> tuple[int, str] | None:
        """(plan index, kind) of the room the instruction goes into."""
        for i in range(len(mem.plan) - 1, -1, -1):
            if mem.plan[i].room:
                return i, mem.plan[i].room
        return None

    def _mark_wrong_room(self, mem: Memory, kind: str) -> None:
        """Here is a room of another kind than the instruction's: remember it, and the way on once out of it."""
        mem.wrong_room, mem.wrong_kind = True, kind
        mem.rejected.append((mem.x, mem.y))
        mem.entered_doors.append((mem.x, mem.y))
        if mem.hall_axis is None:
            mem.hall_axis = self._way_before_the_room(mem)

    @staticmethod
    def _way_before_the_room(mem: Memory) -> float | None:
        """The way I was walking before the walk that took me into this room (own frame), when it was a real walk:
        once out again, the way on (no hallway sentence has told me how the hallway runs)."""
        if len(mem.visited) < 3:
            return None
        (x0, y0), (x1, y1) = mem.visited[-3], mem.visited[-2]
        return math.atan2(y1 - y0, x1 - x0) if math.hypot(x1 - x0, y1 - y0) >= 1.0 else None

    def _in_target_room(self, mem: Memory, views) -> bool:
        """Standing among the marks of the instruction's room (a fridge and a counter for the kitchen) on the
        sentence that goes into it or later -- or, when the room the instruction starts in is of another kind, on
        any sentence past the first, or on the first with none of that room's marks around me: inside it already,
        whatever my count of doors and hallways said."""
        target = self._target_room(mem)
        if target is None:
            return False
        if target[1] not in ONE_PER_HOUSE and _LATER_DOOR_RE.search(mem.plan[target[0]].text.lower()):
            return False  # "the second door on your right into the bedroom": the first bedroom may not be it
        start = _START_ROOM_RE.search(mem.plan[0].text.lower()) if mem.plan else None
        signs = self._room_signs(mem, views)
        if start is not None and start.group(1) != target[1]:
            # out of the first room (none of its marks around me) even if my door rules have not noticed
            first = 0 if signs.get(start.group(1), 0.0) < 8.0 else 1
        else:
            first = target[0]
        return mem.phase >= first and signs.get(target[1], 0.0) >= 12.0

    def _inside_some_room(self, mem: Memory, views) -> bool:
        return any(v >= 8.0 for v in self._room_signs(mem, views).values())

    def _other_kind_of_room(self, mem: Memory, views) -> str | None:
        """Past the instruction's door, standing among the marks of another kind of room and seeing none of the
        named room's: not the room the instruction goes into."""
        target = self._target_room(mem)
        if target is None or mem.phase < target[0]:
            return None
        if any(normalise_word(o.name) in ROOM_SIGNS[target[1]] for lst in views.values() for o in lst):
            return None  # a mark of the named room in sight
        signs = self._room_signs(mem, views)
        kind, share = max(((k, v) for k, v in signs.items()), key=lambda kv: kv[1], default=(None, 0.0))
        return kind if share >= 12.0 else None
