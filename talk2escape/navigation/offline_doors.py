"""How the offline stand-in finds and passes doors: door frames placed in its own frame, the door on the
side a sentence names, a room found to be the wrong one left again, walls and blocked ways avoided."""

from __future__ import annotations

import math

from talk2escape.navigation.offline_reading import (
    VIEW_FOR_SIDE, Memory, Seen, Sentence, door_column, door_range, u_angle, v_for_distance, wrap_angle,
)


class DoorRules:
    """The door part of :class:`~talk2escape.navigation.offline_agent.OfflineMllm` (a mixin: it uses the
    agent's memory, exploration and goal estimate)."""

    @staticmethod
    def _view_blocked(views, view: int, u: float) -> bool:
        """A wall close in front of that direction: little floor, none under that column, or a wall filling the
        view above floor that ends just in front of me."""
        labels = views.get(view, [])
        floor = next((s for s in labels if s.name == "floor"), None)
        wall = next((s for s in labels if s.name == "wall"), None)
        if floor is None or floor.percent < 8 or not floor.u_lo - 0.05 <= u <= floor.u_hi + 0.05:
            return True
        return wall is not None and wall.percent >= 45 and floor.v >= 0.84

    @staticmethod
    def _on_line(mem: Memory, points, bearing: float, dist: float, half_width: float) -> bool:
        """One of ``points`` (own frame) lies on the straight line that way, within ``dist`` + 0.5 m ahead and
        ``half_width`` to either side."""
        a = mem.yaw + bearing
        ux, uy = math.cos(a), math.sin(a)
        for px, py in points:
            dx, dy = px - mem.x, py - mem.y
            along = dx * ux + dy * uy
            if 0.0 < along < dist + 0.5 and abs(-dx * uy + dy * ux) < half_width:
                return True
        return False

    def _blocked_on(self, mem: Memory, bearing: float, dist: float) -> bool:
        """A place where a walk of mine was stopped short lies on the straight line that way."""
        return self._on_line(mem, mem.blocked, bearing, dist, 0.7)

    def _through_wrong_door(self, mem: Memory, bearing: float, dist: float) -> bool:
        """The straight line that way goes through the door of a room I found to be the wrong one."""
        return self._on_line(mem, mem.wrong_doors, bearing, dist, 0.9)

    def _map_doors(self, mem: Memory, views) -> None:
        """Door frames I see now, placed in my own frame (range from their apparent width), merged with the
        ones seen before."""
        for h, s in self._doors(views, (0, 90, 270, 180)):
            r = door_range(s)
            if r is None:
                continue
            x, y = self._ahead(mem, math.radians(h) + u_angle(0.5 * (s.u_lo + s.u_hi)), r)
            for d in mem.doors:
                if math.dist((x, y), (d[0], d[1])) < 1.2:
                    n = d[2]
                    d[0], d[1], d[2] = (d[0] * n + x) / (n + 1), (d[1] * n + y) / (n + 1), n + 1
                    break
            else:
                mem.doors.append([x, y, 1.0])

    # ---- doors ---------------------------------------------------------------------------------
    def _doors(self, views, headings, min_percent: float = 1.0) -> list[tuple[int, Seen]]:
        out = []
        for h in headings:
            for s in views.get(h, []):
                if s.name == "door" and s.percent >= min_percent:
                    out.append((h, s))
        return out

    def _door_target(self, heading: int, s: Seen, why: str, beyond: float = 3.0) -> dict:
        u = door_column(s)
        return {"reasoning": why, "view": heading, "u": round(min(0.97, max(0.03, u)), 3),
                "v": round(v_for_distance(beyond), 3), "_door": heading, "_door_r": door_range(s) or 1.5}

    def _passed_door(self, mem: Memory, views, min_travel: float = 1.0) -> bool:
        """Walked toward the door of the last step and it is no longer ahead that way: through it."""
        if mem.door_from is None or mem.door_bearing is None:
            return False
        dx, dy = mem.x - mem.door_from[0], mem.y - mem.door_from[1]
        if math.hypot(dx, dy) < min_travel or math.cos(math.atan2(dy, dx) - mem.door_bearing) < 0.5:
            return False
        for h, s in self._doors(views, (0, 90, 270, 180), 2.0):
            if abs(wrap_angle(mem.yaw + math.radians(h) + u_angle(s.u) - mem.door_bearing)) < math.radians(35):
                return False  # still ahead
        return True

    def _through_door(self, mem: Memory, sentence: Sentence, views) -> dict:
        """Leave (or enter) a room through a door, then go on with the next sentence."""
        # went through the door I was heading for
        if self._passed_door(mem, views):
            mem.entered_doors.append((mem.x, mem.y))
            if sentence.kind == "leave" and mem.door_xy is not None:
                mem.wrong_doors.append(mem.door_xy)  # the room the instruction leaves is not the goal's
            self._advance(mem)
            mem.door_from = mem.door_bearing = None
            return self._decide(mem, views, None)
        mem.steps_in_phase += 1
        if mem.steps_in_phase > 8:
            self._advance(mem)
            return self._decide(mem, views, None)
        first = mem.steps_in_phase <= 2
        side_view = VIEW_FOR_SIDE.get(sentence.side or "", 0)
        if sentence.kind == "into":
            order = (0, 90, 270)
        elif first and sentence.side in ("left", "right", "around"):
            order = (side_view, 0, 90, 270, 180)
        else:
            order = (0, 90, 270, 180)
        cands = []
        for h, s in self._doors(views, order):
            if (self._stuck_on(h) or self._blocked_way(mem, h, s) or self._near_entered(mem, h, s)
                    or self._wrong_door(mem, h, s)):
                continue
            score = s.percent + (6 if h == order[0] else 0) + (3 if h == mem.door_heading else 0) - (4 if h == 180 else 0)
            if mem.goal_est is not None:
                _, gb = self._to_local(mem, mem.goal_est)
                db = math.radians(h) + u_angle(s.u)
                score += 6 * math.cos(wrap_angle(db - gb))
            cands.append((score, h, s))
        if cands:
            _, h, s = max(cands, key=lambda c: c[0])
            return self._door_target(h, s, f"Heading through the door: '{sentence.text}'")
        return self._explore(mem, sentence, views)

    def _wrong_door(self, mem: Memory, heading: int, s: Seen) -> bool:
        """This door is one I came out of, having found its room the wrong one."""
        if not mem.wrong_doors:
            return False
        p = self._ahead(mem, math.radians(heading) + u_angle(0.5 * (s.u_lo + s.u_hi)), door_range(s) or 1.5)
        return any(math.dist(p, q) < 1.3 for q in mem.wrong_doors)

    def _near_entered(self, mem: Memory, heading: int, s: Seen) -> bool:
        """A door in this direction is one I already went through into a wrong room."""
        if not mem.rejected or not mem.entered_doors:
            return False
        p = self._ahead(mem, math.radians(heading) + u_angle(s.u), 1.5)
        return any(math.dist(p, q) < 1.3 for q in mem.entered_doors[-1:]) and not mem.wrong_room

    def _side_door(self, mem: Memory, sentence: Sentence, views, far: float | None) -> dict:
        """Walk down the hallway and turn through the first door on the named side."""
        if mem.approached == "side door" and self._passed_door(mem, views, 1.2):
            mem.entered_doors.append((mem.x, mem.y))
            self._advance(mem)
            mem.hall_dir = None
            return self._decide(mem, views, None)
        side = sentence.side if sentence.side in ("left", "right") else None
        if side is None and mem.goal_est is not None:
            side = "left" if self._to_local(mem, mem.goal_est)[1] > 0 else "right"
        mem.steps_in_phase += 1
        walk = mem.travel_dir if mem.travel_dir is not None else mem.yaw
        if not self._inside_some_room(mem, views):
            mem.hall_axis = walk
        sign = -1.0 if side == "right" else 1.0
        cands: list[tuple[int, Seen]] = []
        if side is not None:
            for h, d in self._doors(views, (0, 90, 270, 180), 1.0):
                if not 0.08 < d.u < 0.92:
                    continue
                rel = wrap_angle(mem.yaw + math.radians(h) + u_angle(d.u) - walk) * sign  # > 0: toward the side
                if math.radians(50) <= rel <= math.radians(130) or (math.radians(20) <= rel < math.radians(50) and d.percent >= 2.5):
                    cands.append((h, d))
        for h, s in sorted(cands, key=lambda c: -c[1].percent):
            bearing = math.radians(h) + u_angle(s.u)
            door_xy = self._ahead(mem, bearing, 1.5)
            if (mem.rejected and any(math.dist(door_xy, q) < 1.6 for q in mem.entered_doors)) or self._wrong_door(mem, h, s):
                continue  # the door to the look-alike room I came out of
            if mem.goal_est is not None and far is not None and far > self.far_goal_m:
                # the guide's goal lies farther along the hallway than this door: not this one
                gd, gb = self._to_local(mem, mem.goal_est)
                along = gd * math.cos(gb)
                if along > 2.0:
                    continue
            if self._stuck_on(h) or self._blocked_way(mem, h, s):
                continue
            mem.approached = "side door"
            t = self._door_target(h, s, f"Taking the door on my {side}: '{sentence.text}'", beyond=2.5)
            return t
        mem.approached = None
        return self._walk_hall(mem, views, f"Walking down the hallway, looking for the door on my {side or 'side'}.")

    def _walk_hall(self, mem: Memory, views, why: str) -> dict:
        """Keep going along the open floor ahead (the hallway), or the way I decided to go."""
        if mem.hall_dir is not None:
            rel = wrap_angle(mem.hall_dir - mem.yaw)
            if abs(rel) > math.radians(50):
                view, u = self._heading_to_view(math.degrees(rel))
                return {"reasoning": why, "view": view, "u": u, "v": v_for_distance(2.0)}
        if mem.travel_dir is not None:
            if not self._inside_some_room(mem, views):
                mem.hall_axis = mem.travel_dir
            rel = math.degrees(wrap_angle(mem.travel_dir - mem.yaw))
            view, u = self._heading_to_view(rel)
            floor = next((s for s in views.get(view, []) if s.name == "floor"), None)
            if floor is not None and floor.percent >= 8 and not self._stuck_on(view):
                return {"reasoning": why, "view": view, "u": round(u, 3), "v": round(v_for_distance(3.0), 3)}
        heads = (0, 90, 270) if not self._stuck_on(0) else (90, 270, 180)
        best, best_score = None, -1e9
        for h in heads:
            floor = next((s for s in views.get(h, []) if s.name == "floor"), None)
            if floor is None or self._stuck_on(h):
                continue
            far_floor = 0.5 - floor.v  # floor reaching high in the image: a long open stretch
            score = floor.percent + 60 * far_floor + (25 if h == 0 else 0)
            if score > best_score:
                best, best_score = (h, floor), score
        if best is None:
            return self._explore(mem, None, views)
        h, floor = best
        return {"reasoning": why, "view": h, "u": round(min(0.9, max(0.1, floor.u)), 3),
                "v": round(v_for_distance(3.0), 3)}

    def _turn_into_hall(self, mem: Memory, views, side: str, why: str) -> dict:
        """Turn left or right into a hallway: a quarter turn from the way I came through the door, not from where
        the robot happens to face on arriving (its last path segment may already bend along the hallway)."""
        if mem.travel_dir is None:
            return self._turn_to_open(mem, views, VIEW_FOR_SIDE[side], why)
        want = wrap_angle(mem.travel_dir + (math.pi / 2 if side == "left" else -math.pi / 2))
        view, u = self._heading_to_view(math.degrees(wrap_angle(want - mem.yaw)))
        floor = next((s for s in views.get(view, []) if s.name == "floor"), None)
        if floor is None or self._stuck_on(view) or self._view_blocked(views, view, u):
            return self._turn_to_open(mem, views, VIEW_FOR_SIDE[side], why)
        mem.hall_axis = want  # the hallway I turn into runs this way
        return {"reasoning": why, "view": view, "u": round(u, 3), "v": round(v_for_distance(2.5), 3)}

    def _turn_to_open(self, mem: Memory, views, heading: int, why: str) -> dict:
        floor = next((s for s in views.get(heading, []) if s.name == "floor"), None)
        mem.hall_axis = wrap_angle(mem.yaw + math.radians(heading))  # the hallway I turn into runs this way
        u = floor.u if floor else 0.5
        return {"reasoning": why, "view": heading, "u": round(min(0.9, max(0.1, u)), 3), "v": round(v_for_distance(2.5), 3)}

    @staticmethod
    def _beyond_door(mem: Memory) -> bool:
        """My position is past the door I last walked toward (along the line I walked it on)."""
        if mem.door_from is None or mem.door_bearing is None or mem.door_xy is None:
            return False
        dx, dy = mem.x - mem.door_from[0], mem.y - mem.door_from[1]
        along = dx * math.cos(mem.door_bearing) + dy * math.sin(mem.door_bearing)
        return along >= math.dist(mem.door_from, mem.door_xy) + 0.3

    def _leave_wrong_room(self, mem: Memory, views, far: float | None) -> dict:
        """In a look-alike room: back out through its door toward the guide's goal, then on along the hallway."""
        if self._passed_door(mem, views, 1.2) or self._beyond_door(mem):
            if True:
                mem.wrong_room, mem.wrong_kind = False, None
                if mem.door_xy is not None:
                    mem.wrong_doors.append(mem.door_xy)
                # out in the hallway: go on the way the guide's goal lies (else on the way I was walking down
                # the hallway before), and take the next door on that side
                if mem.hall_axis is not None:
                    axis = mem.hall_axis
                    if mem.goal_est is not None:
                        g = math.atan2(mem.goal_est[1] - mem.y, mem.goal_est[0] - mem.x)
                        if math.cos(g - axis) < 0:
                            axis = wrap_angle(axis + math.pi)
                    mem.hall_dir = axis
                elif mem.goal_est is not None:
                    gd, gb = self._to_local(mem, mem.goal_est)
                    along = round(gb / (math.pi / 2)) * (math.pi / 2)
                    mem.hall_dir = wrap_angle(mem.yaw + (along if abs(wrap_angle(gb - along)) < math.radians(60) else 0.0))
                # back to the door sentence of the instruction
                idx = next((i for i, s in enumerate(mem.plan) if s.kind == "side_door"),
                           next((i for i, s in enumerate(mem.plan) if s.kind == "into"), mem.phase))
                mem.phase, mem.steps_in_phase = idx, 1
                why = ("Back in the hallway; going on toward where the guide said the goal is." if mem.goal_est is not None
                       else "Back in the hallway; going on down it to the instruction's door.")
                return self._walk_hall(mem, views, why)
        cands = []
        for h, s in self._doors(views, (0, 90, 270, 180)):
            if self._stuck_on(h):
                continue
            score = s.percent + (3 if h == mem.door_heading else 0)
            if mem.goal_est is not None:
                _, gb = self._to_local(mem, mem.goal_est)
                score += 2 * math.cos(wrap_angle(math.radians(h) + u_angle(s.u) - gb))
            cands.append((score, h, s))
        if cands:
            _, h, s = max(cands, key=lambda c: c[0])
            if mem.wrong_kind is not None:
                target = self._target_room(mem)
                why = (f"This looks like a {mem.wrong_kind}, not the {target[1] if target else 'room'} the instruction "
                       "goes into. Leaving it through the door.")
            else:
                why = (f"The guide says the goal is about {far or 0:.1f} m away, not here: this is a look-alike room. "
                       "Leaving it through the door.")
            # just out through the door: the hallway is narrow, and across it is another room's door
            return self._door_target(h, s, why, beyond=(door_range(s) or 1.5) + 0.8)
        return self._explore(mem, None, views, avoid_goal_object=True)
