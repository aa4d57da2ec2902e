"""The offline MLLM stand-in: a deterministic rule-based navigator that reads the same prompt a real
MLLM reads and answers in the same JSON.

What it sees is exactly the prompt: the instruction, the action history, any Navigation Assistance
block, the topological map when the agent is MapGPT-style, and for each of the four views the list
of recognised objects with their image positions (the simulator's segmentation standing in for an
MLLM's recognition). It never sees the goal position, the reference path or the house layout. It
remembers only its own previous prompts and answers within the episode, as a chat-based MLLM would.

It keeps a rough idea of where it is from its own answers ("walked toward u in view V, travelled
D m": dead reckoning in its own frame; the map's coordinates and heading when the prompt has a map),
so that a guide's hint ("the goal is on your right, turn right about 60 degrees, 6.5 m") can be
remembered as a place, and later compared with where it is.

Policy, in order:
1. A fresh hint from the guide: "very close" -> approach the goal object if seen, else stop;
   otherwise turn the way the hint says and walk that way (and remember where the goal should be).
2. The instruction's final object in view once the route part of the instruction is done: walk to
   the floor in front of it; stop once it is close in front -- unless the guide's hint says the goal
   is still far from here, in which case this is the wrong room: leave it again and go on.
3. The current sentence:
   - leave a room: walk through a door (first on the side the sentence names);
   - walk down a hallway and take a door on the named side: the first door seen on that side (it
     cannot count doors reliably), skipping a door the guide's hint says is short of the goal and a
     door already found to lead to the wrong room;
   - go into a room: through the door ahead;
   - a landmark to walk toward (not one merely passed): walk to it.
4. Otherwise explore: the side the sentence names, else the most open floor, avoiding places
   already visited.
"""

from __future__ import annotations

import json
import math

from talk2escape.navigation.assistance import parse_hint
from talk2escape.navigation.mllm.prompt import Prompt

from talk2escape.navigation.offline_doors import DoorRules
from talk2escape.navigation.offline_rooms import RoomRules
from talk2escape.navigation.offline_gta import (ROOM_RADIUS_M, TRAVELLED_RE, backtrack, choose_candidate,
                                                failed_candidates, in_room, read_map, remember_objects,
                                                room_elsewhere, room_marks, without_candidates)
from talk2escape.navigation.offline_reading import (
    HEADING_RE, HERE_RE, MOVE_RE, TAN_HALF_HFOV, VIEW_FOR_SIDE, Memory, Seen, Sentence, distance_for_v,
    door_column, door_range, floor_before, last_move, latest_hint, normalise_word, parse_plan, parse_prompt_full, u_angle,
    v_for_distance, wrap_angle,
)


NEW_GROUND_M = 1.5  # open floor whose target lies this far from every place visited is new ground
MAPPED_OBJECT_NEAR_M = 1.2  # a mapped object nearer than this and not in sight is not where the map put it
LEG_END_M = 0.8  # this near the end of the stretch a guide told me to walk, I have walked it


class OfflineMllm(DoorRules, RoomRules):
    """Deterministic stand-in for an MLLM (backend ``offline``). One instance per episode."""

    name = "offline"
    model = "offline-rules"

    def __init__(self, stop_percent: float = 12.0, approach_percent: float = 6.0, phase_patience: int = 3,
                 far_goal_m: float = 2.6, pursue_patience: int = 3, beside_percent: float = 20.0,
                 passed_percent: float = 8.0, passing_patience: int = 3, approach_patience: int = 3):
        self.beside_percent = beside_percent  # the goal object this large in a side or back view: beside me
        self.passed_percent = passed_percent  # a passed-by landmark ahead, smaller than this: not passed yet
        self.passing_patience = passing_patience  # steps to spend walking past such a landmark
        self.approach_patience = approach_patience  # approaches of a goal object in sight before I call it here
        self.pursue_patience = pursue_patience  # steps after a hint that still head for the hinted place
        self.stop_percent = stop_percent
        self.approach_percent = approach_percent
        self.phase_patience = phase_patience
        self.far_goal_m = far_goal_m  # the hint's goal farther than this from here: not the goal
        self.mem = Memory()
        self.last_latency_s = 0.0

    def complete(self, prompt: Prompt) -> str:
        instruction, history, assistance, map_text, views = parse_prompt_full(prompt)
        if not views:
            return json.dumps({"reasoning": "No views in the prompt; holding.", "view": 0, "u": 0.5, "v": 0.9})
        self._map = read_map(prompt, map_text)  # a GTA-style map with candidate waypoints, if the prompt has one
        cot = "Think step by step" in (prompt.system or "")
        mem = self.mem
        reasked = self._map is not None and (self._map.refused_candidates or self._map.refused_point)
        if self._map is not None:  # a candidate I was stopped short of is shut for me, whatever the map offers
            self._map = without_candidates(self._map, failed_candidates(history))
            remember_objects(mem.mapped, self._map)
        if reasked and mem.last_answer is not None:
            if self._map.refused_reason == "blocked" and mem.goal_approaches and self._room_elsewhere(mem) is None:
                # walking up to the goal object and the floor before it is taken: as close as I get
                answer = {"reasoning": "The way to the goal object is blocked right in front of me: I am as close "
                                       "as I get; the instruction ends here.", "stop": True}
                mem.last_answer = answer
                return self._reply(answer, cot, mem)
            # the map refused my last answer: a door I was heading for by the map's opening that way, else explore
            # by the map (the step's memory is already updated)
            answer = self._door_by_map(mem) if self._map.refused_point else None
            if answer is None:
                answer = self._explore(mem, mem.plan[min(mem.phase, len(mem.plan) - 1)] if mem.plan else None, views)
            mem.last_answer = answer
            return self._reply({k: v for k, v in answer.items() if not k.startswith("_")}, cot, mem)
        if instruction != mem.instruction:
            self.mem = mem = Memory(instruction=instruction, plan=parse_plan(instruction))
        mem.steps += 1
        self._last_move = last_move(history) if len(history) > mem.history_len else None
        self._update_pose(mem, history, map_text)
        self._map_doors(mem, views)
        if cot:
            self._review_progress(mem, views)
        answer = None
        if self._map is not None:
            # two walks in a row that got nowhere (a short walk that reached its point got where it went): back
            short = [float(m.group(1)) for h in history[-2:] if (m := TRAVELLED_RE.search(h)) and "Reached" not in h]
            mem.stuck_steps = mem.stuck_steps + 1 if len(short) == 2 and max(short) < 0.5 else 0
            # (not while walking up to the goal object: a short walk there is arriving, and the rules stop)
            if mem.stuck_steps >= 1 and not mem.goal_approaches:
                answer = backtrack(self._map, (mem.x, mem.y), mem.visited[:-1])
                if answer is not None:
                    mem.stuck_steps = -2  # give the way on two steps before backtracking again
        if answer is None:
            answer = self._decide(mem, views, latest_hint(assistance))
        mem.last_answer = answer
        mem.door_heading = answer.get("_door")
        if mem.door_heading is not None:
            mem.door_from = (mem.x, mem.y)
            mem.door_bearing = wrap_angle(mem.yaw + math.radians(answer["view"]) + u_angle(answer["u"]))
            r = answer.get("_door_r", 1.5)
            mem.door_xy = (mem.x + r * math.cos(mem.door_bearing), mem.y + r * math.sin(mem.door_bearing))
        else:
            mem.door_from = mem.door_bearing = None
        answer = {k: v for k, v in answer.items() if not k.startswith("_")}
        return self._reply(answer, cot, mem)

    def _reply(self, answer: dict, cot: bool, mem: Memory) -> str:
        """The JSON answer; asked to think step by step, the thoughts first, in plain text."""
        if not cot:
            return json.dumps(answer)
        done = [s.text for s in mem.plan[:mem.phase]]
        now = mem.plan[min(mem.phase, len(mem.plan) - 1)].text if mem.plan else "(no instruction parsed)"
        thoughts = [f"1. Done so far: {'; '.join(done) if done else 'nothing yet'}.", f"2. Next: {now}",
                    f"3. {answer.get('reasoning', '')}", "4. Decision: " + ("stop." if answer.get("stop") else
                                                                          "walk on, as below.")]
        return "\n".join(thoughts) + "\n" + json.dumps(answer)

    def _review_progress(self, mem: Memory, views) -> None:
        """Thinking step by step (Chain-of-Thought) re-reads the instruction against the views: a later
        sentence's landmark plainly in sight means the sentences before it are behind me."""
        for k in range(mem.phase + 1, len(mem.plan)):
            for label in mem.plan[k].landmarks:
                seen = self._best(views, label)
                if seen and seen[1].percent >= self.stop_percent and not mem.plan[k].is_goal:
                    mem.phase, mem.steps_in_phase, mem.approached = k, 0, None
                    return

    # ---- where am I (own frame) -------------------------------------------------------------------
    def _update_pose(self, mem: Memory, history: list[str], map_text: str) -> None:
        if len(history) > mem.history_len and mem.last_answer is not None and not mem.last_answer.get("stop"):
            m = MOVE_RE.search(history[-1])
            if m:
                u, view, d = float(m.group(1)), int(m.group(3)), float(m.group(4) or 0.0)
                bearing = mem.yaw + math.radians(view) + u_angle(u)
                mem.x += d * math.cos(bearing)
                mem.y += d * math.sin(bearing)
                if "obstacle ahead" in history[-1] or d < 0.4:  # something in the way, just beyond
                    mem.blocked.append((mem.x + 0.5 * math.cos(bearing), mem.y + 0.5 * math.sin(bearing)))
                if m.group(5) is not None:  # the history says how far I turned: my heading follows that
                    turned = math.radians(float(m.group(5))) * (1.0 if m.group(6) == "left" else -1.0)
                    mem.yaw = wrap_angle(mem.yaw + turned)
                elif d > 0.3 or view != 0:
                    mem.yaw = wrap_angle(bearing)  # the robot turns to face its target
        mem.history_len = len(history)
        here, head = HERE_RE.search(map_text or ""), HEADING_RE.search(map_text or "")
        if here and head:  # a map in the prompt: its (odometry) coordinates are better than my guess
            mem.x, mem.y, mem.yaw = float(here.group(1)), float(here.group(2)), math.radians(float(head.group(1)))
        if mem.visited:
            px, py = mem.visited[-1]
            if math.hypot(mem.x - px, mem.y - py) >= 0.6:
                mem.travel_dir = math.atan2(mem.y - py, mem.x - px)
        mem.visited.append((mem.x, mem.y))

    def _to_local(self, mem: Memory, p: tuple[float, float]) -> tuple[float, float]:
        """(distance, bearing left-positive) of an own-frame point from where I stand."""
        dx, dy = p[0] - mem.x, p[1] - mem.y
        return math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - mem.yaw)

    def _ahead(self, mem: Memory, bearing: float, dist: float) -> tuple[float, float]:
        a = mem.yaw + bearing
        return mem.x + dist * math.cos(a), mem.y + dist * math.sin(a)

    def _guide_agrees(self, mem: Memory, far: float | None) -> bool:
        """Could the goal be right here, by the guide's last hint? Yes without a hint or when its goal is near.
        When its hints run along the way (they do not agree on one place), its distance bounds how far the goal
        was from where I heard it, and past the first step the straight line it drew says little more."""
        if far is None or far <= self.far_goal_m:
            return True
        if mem.leg_beyond is not None:
            return False  # told the way: far is how much of it is left
        if mem.hints_straight is False and mem.hint_from is not None and mem.hint_dist is not None:
            walked = math.dist((mem.x, mem.y), mem.hint_from)
            return walked > 1.0 and walked <= mem.hint_dist + 1.0
        return False

    def _goal_far(self, mem: Memory) -> float | None:
        """How far the guide's goal is from here (None without a directional hint)."""
        if mem.goal_est is None or mem.very_close:
            return None
        d = self._to_local(mem, mem.goal_est)[0]
        # told the way: the rest of the leg and the way past it; past the leg's end, the way less what I walked on
        return d if mem.leg_beyond is None else max(0.0, mem.leg_beyond - d) if mem.leg_done else d + mem.leg_beyond

    # ---- policy --------------------------------------------------------------------------------
    def _decide(self, mem: Memory, views: dict[int, list[Seen]], hint) -> dict:
        approaches, mem.goal_approaches = mem.goal_approaches, 0  # consecutive: any other step resets it
        goal = next((s for s in mem.plan if s.is_goal), mem.plan[-1] if mem.plan else None)
        goal_label = goal.landmarks[-1] if goal and goal.landmarks else (goal.passing[-1] if goal and goal.passing else None)

        # 1. a new hint from the guide
        if hint is not None and hint[0] != mem.last_hint_step:
            mem.last_hint_step = hint[0]
            h = parse_hint(hint[1])
            if h is not None and h.very_close:
                mem.very_close, mem.goal_est, mem.pursue_steps, mem.leg_beyond = True, (mem.x, mem.y), 0, None
                mem.hint_dist = None  # the next directional hint is not compared with this place
                mem.very_close_heard += 1
                mem.phase = len(mem.plan) - 1
                seen = self._best(views, goal_label)
                # the goal object beside or behind me, heard for the first time: one step to face it;
                # in front of me, out of sight, or said again: this is the place
                if seen and seen[0] != 0 and mem.very_close_heard == 1:
                    return self._go_to(mem, seen, goal_label, "The guide says I am very close; approaching the goal.")
                return {"reasoning": "The guide says I am very close to the goal; stopping.", "stop": True}
            if h is not None and h.turn_deg is not None:
                mem.very_close = False
                turn = math.radians(h.turn_deg)
                dist = h.distance_m if h.distance_m is not None else 3.0
                est = self._ahead(mem, turn, dist)
                route = h.along_m is not None and h.along_m > dist  # told the way: walk the leg, the goal is past it
                if route:
                    mem.hints_straight = False  # its distance runs along the way
                elif mem.goal_est is not None and mem.hint_dist is not None:
                    # a straight-line guide's hints agree on the goal's place up to my own drift and its rounding
                    mem.hints_straight = math.dist(est, mem.goal_est) <= max(1.5, 0.25 * dist)
                mem.leg_beyond, mem.leg_done = (h.along_m - dist if route else None), False
                dist = h.along_m if route else dist
                mem.goal_est, mem.hint_from, mem.hint_dist = est, (mem.x, mem.y), dist
                mem.pursue_steps = self.pursue_patience
                mem.approached = None
                if dist > self.far_goal_m:
                    # the goal object close by, but the guide points elsewhere: a look-alike. If the
                    # guide points at the object, it is the right one and just a bit farther away.
                    seen = self._best(views, goal_label)
                    if seen and seen[1].percent >= 4:
                        bearing = math.radians(seen[0]) + u_angle(seen[1].u)
                        mem.wrong_room = abs(wrap_angle(bearing - turn)) > math.radians(60)
                    else:
                        mem.wrong_room = False
                if mem.wrong_room:  # a look-alike room: leaving it comes first (later steps: _leave_wrong_room)
                    mem.pursue_steps = 0
                said = (f"the way to the goal goes {h.direction} about {h.angle_deg or 0:.0f} degrees for "
                        f"{h.distance_m:.1f} m, the goal {dist:.1f} m along it" if route else
                        f"the goal is {h.direction} about {h.angle_deg or 0:.0f} degrees, {dist:.1f} m away")
                return self._toward_goal(mem, views, f"The guide says {said}")

        if not mem.plan:
            return self._explore(mem, None, views)
        if mem.leg_beyond is not None and not mem.leg_done:
            mem.leg_done = self._to_local(mem, mem.goal_est)[0] < LEG_END_M
        far = self._goal_far(mem)
        # a look-alike left behind: on to where my map has the instruction's room, for a few steps
        if mem.room_dest is not None and mem.room_steps < 8 and math.dist((mem.x, mem.y), mem.room_dest) > 3.0:
            mem.room_steps += 1
            return self._toward_goal(mem, views, "Heading for the room the instruction ends in, where my map has "
                                                 "its furniture", goal=mem.room_dest)
        mem.room_dest = None

        # 2. the goal object, once the route part is done (or the sentence walks right to it)
        goal_index = next((i for i, s in enumerate(mem.plan) if s.is_goal), len(mem.plan) - 1)
        if mem.phase < goal_index and self._in_target_room(mem, views):
            mem.phase, mem.steps_in_phase, mem.approached = goal_index, 0, None  # in the room: the rest is the goal
        sentence = mem.plan[min(mem.phase, len(mem.plan) - 1)]
        # the route is done when the instruction is, or when the guide's goal is right around here
        route_done = (sentence.kind in ("goal", "toward") or mem.phase >= len(mem.plan) - 1
                      or (far is not None and far <= self.far_goal_m))
        seen_goal = self._best(views, goal_label, exclude=self._rejected_views(mem, views, goal_label))
        if goal_label and seen_goal and route_done and not mem.wrong_room:
            # a goal-named object in a room of another kind (a sink among a toilet and a bathtub, where the
            # instruction ends in the kitchen): a look-alike, left as such (without a guide's word on it)
            other = None if mem.goal_est is not None or mem.very_close else self._other_kind_of_room(mem, views)
            if other is not None:
                self._mark_wrong_room(mem, other)
                return self._leave_wrong_room(mem, views, far)
            heading, s = seen_goal
            guide_agrees = self._guide_agrees(mem, far)
            # a landmark the last stretch passes is still ahead, farther than the object: this is not
            # the object the instruction ends at (the route has not passed it yet); walk on past it
            ahead = self._unpassed(mem, views) if mem.goal_est is None else None  # no hint yet
            if ahead is not None:
                return ahead
            near = heading == 0 and (s.percent >= self.stop_percent or (mem.approached == goal_label and s.percent >= 4))
            # right beside or behind me (too close to turn and walk up to), or walked up to for several
            # steps and still in sight: as close as I get
            beside = heading != 0 and s.percent >= self.beside_percent
            # (a thin object -- a lamp -- stays small however close: then the walk that got nowhere says it)
            no_progress = self._last_move is not None and self._last_move[1] < 0.5
            reached = approaches >= self.approach_patience and (s.percent >= self.approach_percent or no_progress)
            elsewhere = self._room_elsewhere(mem) if near or beside or reached else None
            if (near or beside or reached) and guide_agrees and elsewhere is None:
                where = "right in front of me" if near else ("right beside me" if beside else "here, as close as I get")
                return {"reasoning": f"The {goal_label} is {where}; the instruction ends here.", "stop": True}
            if elsewhere is not None:  # my map has the room's marks away from here
                mem.rejected.append((mem.x, mem.y))
                mem.room_dest, mem.room_steps = elsewhere, 1
                return self._toward_goal(mem, views, f"This {goal_label} is not in the room the instruction ends "
                                                     f"in: my map has that room's furniture "
                                                     f"{math.dist((mem.x, mem.y), elsewhere):.1f} m away", goal=elsewhere)
            if near:
                # the guide said the goal is farther: a look-alike room; go back out and on
                mem.rejected.append(self._ahead(mem, 0.0, 1.0))
                mem.wrong_room, mem.goal_seen_at = True, None
            else:
                mem.phase = len(mem.plan) - 1
                mem.goal_approaches = approaches + 1
                # my map keeps where it stands: if a walk toward it fails and it drops out of sight, I explore
                # toward it instead of away from it
                mem.goal_seen_at = self._ahead(mem, math.radians(heading) + u_angle(s.u),
                                               distance_for_v(floor_before(s)))
                return self._go_to(mem, seen_goal, goal_label, f"I can see the {goal_label} where the instruction ends.")

        # the goal object out of sight now, but placed on my GTA map where I saw it earlier: back to it
        if goal_label and not seen_goal and route_done and not mem.wrong_room:
            back = self._to_mapped_object(mem, views, goal_label)
            if back is not None:
                return back

        # a room of another kind than the one the instruction goes into (a toilet when it names the office)
        # (not once the guide has said I am very close: then the goal is in this room, whatever it looks like)
        if not mem.wrong_room and not mem.very_close and goal_label and not self._best(views, goal_label):
            other = self._other_kind_of_room(mem, views)
            if other is not None:
                self._mark_wrong_room(mem, other)
        if mem.wrong_room:
            return self._leave_wrong_room(mem, views, far)

        # the guide's goal, a few steps after the hint: still heading for it (my own estimate, in my frame)
        # (told the way: until the leg's end is reached; from there the instruction goes on)
        if mem.pursue_steps > 0 and far is not None and far > self.far_goal_m and not mem.leg_done:
            mem.pursue_steps -= 1
            told = (f"walking the way the guide told me: its stretch ends about {far - mem.leg_beyond:.1f} m from "
                    f"here" if mem.leg_beyond is not None else
                    f"heading for where the guide said the goal is, about {far:.1f} m from here")
            return self._toward_goal(mem, views, f"Still {told} by my own reckoning")
        mem.pursue_steps = 0

        # 3. the current sentence
        if sentence.kind in ("leave", "into"):
            return self._through_door(mem, sentence, views)
        if sentence.kind in ("hall", "side_door"):
            nxt = mem.plan[mem.phase + 1] if mem.phase + 1 < len(mem.plan) else None
            if sentence.kind == "hall":
                if mem.steps_in_phase == 0 and sentence.side in ("left", "right"):
                    mem.steps_in_phase += 1
                    return self._turn_into_hall(mem, views, sentence.side, "Turning into the hallway.")
                if nxt is not None and nxt.kind == "side_door":
                    self._advance(mem)  # walk down the hallway while looking for the door
                    return self._side_door(mem, nxt, views, far)
                if nxt is not None and nxt.kind == "into":
                    mem.steps_in_phase += 1
                    if mem.steps_in_phase > self.phase_patience:
                        self._advance(mem)
                    return self._walk_hall(mem, views, "Walking down the hallway.")
                mem.steps_in_phase += 1
                if mem.steps_in_phase > self.phase_patience:
                    self._advance(mem)
                return self._walk_hall(mem, views, "Walking down the hallway.")
            return self._side_door(mem, sentence, views, far)
        # toward / goal: the sentence's landmarks, else explore
        for label in sentence.landmarks:
            seen = self._best(views, label)
            if seen:
                if mem.approached == label and (seen[1].percent >= self.approach_percent or seen[0] != 0):
                    self._advance(mem)
                    return self._decide(mem, views, None)
                return self._go_to(mem, seen, label, f"Heading to the {label} mentioned in: '{sentence.text}'")
        mem.steps_in_phase += 1
        if mem.steps_in_phase > self.phase_patience and not sentence.is_goal:
            self._advance(mem)
        return self._explore(mem, sentence, views)

    def _unpassed(self, mem: Memory, views) -> dict | None:
        """Walk past a landmark the last stretch passes ("..., passing the red sofa on your left") while it
        is still ahead and small (far); once it is close, out of the front view, or after
        ``passing_patience`` steps, it counts as passed."""
        if mem.passing_steps >= self.passing_patience:
            return None
        for s_ in mem.plan[mem.phase:]:
            if s_.kind not in ("toward", "goal"):
                continue
            for label in s_.passing:
                if label in mem.passed:
                    continue
                front = next((s for s in views.get(0, []) if normalise_word(s.name) == label), None)
                if front is None or front.percent >= self.passed_percent:
                    mem.passed.add(label)  # beside me or behind me by now
                    continue
                mem.passing_steps += 1
                mem.approached = None
                # keep it on the side the instruction says: aim just past its other edge
                if s_.passing_side == "left":
                    u = min(0.95, front.u_hi + 0.08)
                elif s_.passing_side == "right":
                    u = max(0.05, front.u_lo - 0.08)
                else:
                    u = front.u
                return {"reasoning": f"The {label} I am to pass is still ahead; walking on past it "
                                     f"('{s_.text}').", "view": 0, "u": round(u, 3), "v": round(floor_before(front), 3)}
        return None

    # ---- the guide's goal: a direction to a place, not a path -------------------------------------
    def _room_elsewhere(self, mem: Memory) -> tuple[float, float] | None:
        """Where my GTA map has the instruction's room when the goal-named object here is not in it (no hint yet)."""
        room, goal = self._target_room(mem), next((s for s in mem.plan if s.is_goal), None)
        label = goal.landmarks[-1] if goal and goal.landmarks else None
        if self._map is None or room is None or label is None or mem.goal_est is not None or mem.room_steps:
            return None
        return room_elsewhere(mem.mapped, (mem.x, mem.y), label, room_marks(mem.plan, room[1]))

    def _to_mapped_object(self, mem: Memory, views, label: str) -> dict | None:
        """Toward the nearest object of this name that my GTA map has placed (not one in a room I turned away
        from as a look-alike, nor one where I stand and do not see it), as toward a guide's goal."""
        reading = getattr(self, "_map", None)
        if reading is None:
            return None
        room, here = self._target_room(mem), (mem.x, mem.y)
        known = in_room(mem.mapped, label, room_marks(mem.plan, room[1])) if room and mem.goal_est is None else None
        if known is not None:  # my map has shown me the instruction's room: its own one, else into it, else look here
            inside = [p for p in known[0] if MAPPED_OBJECT_NEAR_M < math.dist(p, here)
                      and not any(math.dist(p, q) < 1.5 for q in mem.rejected)]
            if not inside and any(math.dist(k, here) <= ROOM_RADIUS_M for k in known[1]):
                return None
            goal = min(inside or known[1], key=lambda p: math.dist(p, here))
            return self._toward_goal(mem, views, f"My map has {'a ' + label if inside else 'the furniture'} of the "
                                                 f"room the instruction ends in {math.dist(goal, here):.1f} m away; "
                                                 "going there", goal=goal)
        spots = [o for o in reading.objects if normalise_word(o.name) == label and o.distance_m > MAPPED_OBJECT_NEAR_M
                 and not any(math.dist(o.xy, q) < 1.5 for q in mem.rejected)]
        if not spots:
            return None
        spot = min(spots, key=lambda o: o.distance_m)
        return self._toward_goal(mem, views, f"My map has the {label} {spot.distance_m:.1f} m {spot.side}, where I "
                                             f"saw it at step {spot.last_step}; going back to it", goal=spot.xy)

    def _toward_goal(self, mem: Memory, views, why: str, goal: tuple[float, float] | None = None) -> dict:
        """Head for the hinted goal (or ``goal``) through the doors I know and the free space: a door that way (not
        past the end of a stretch the guide told); straight on if open (that stretch is, by its word); else the door
        (seen now or remembered) that makes the shortest detour; else the open floor nearest that direction."""
        route, goal = goal is None and mem.leg_beyond is not None, mem.goal_est if goal is None else goal
        gd, gb = self._to_local(mem, goal)
        visible = []
        for h, s in self._doors(views, (0, 90, 270, 180)):
            if self._stuck_on(h) or self._wrong_door(mem, h, s):
                continue
            b = math.radians(h) + u_angle(0.5 * (s.u_lo + s.u_hi))
            r = door_range(s) or 2.0
            # not the door I am standing in, nor one a walk of mine failed to reach
            if r > 0.9 and not self._blocked_on(mem, b, min(r, 2.5)):
                visible.append((h, s, b, r))
        on_the_way = [c for c in visible if abs(wrap_angle(c[2] - gb)) < math.radians(35) and c[3] < gd + 1.0 - 0.5 * route]
        if on_the_way:
            h, s, _, _ = min(on_the_way, key=lambda c: abs(wrap_angle(c[2] - gb)))
            return self._door_target(h, s, f"{why}; there is a door that way, going through it.", beyond=2.5)
        detour = self._along_the_hallway(mem, views, visible, gd, gb, why)
        if detour is not None:
            return detour
        view, u = self._heading_to_view(math.degrees(gb))
        shut = self._view_blocked(views, view, u) or self._blocked_on(mem, gb, min(gd, 2.5))
        if not self._stuck_on(view) and (route or not (shut or self._through_wrong_door(mem, gb, min(gd, 2.5)))):
            return {"reasoning": f"{why}; the way there looks open.", "view": view, "u": round(u, 3),
                    "v": round(v_for_distance(min(gd, 2.5)), 3)}
        if getattr(self, "_map", None) is not None:  # a GTA-style map: the candidate that makes the shortest detour
            pick = self._map_detour(mem, goal, why)
            if pick is not None:
                return pick
        cands = []
        for h, s, b, r in visible:
            p = self._ahead(mem, b, r)
            cands.append((r + math.dist(p, goal), h, s, None))
        for x, y, _ in mem.doors:  # doors I saw earlier and cannot see from here
            d, b = self._to_local(mem, (x, y))
            failed = self._blocked_on(mem, b, min(d, 2.5)) or self._stuck_on(self._heading_to_view(math.degrees(b))[0])
            if d < 0.9 or failed or any(math.dist((x, y), self._ahead(mem, c[2], c[3])) < 1.2 for c in visible):
                continue
            cands.append((d + math.dist((x, y), goal) + 0.5, None, None, (b, d)))
        if cands:
            _, h, s, remembered = min(cands, key=lambda c: c[0])
            if s is not None:
                return self._door_target(h, s, f"{why}; a wall is in the way, so through the door that leads "
                                                "there.", beyond=2.5)
            b, d = remembered
            view, u = self._heading_to_view(math.degrees(b))
            return {"reasoning": f"{why}; a wall is in the way; back to the door I saw earlier.", "view": view,
                    "u": round(u, 3), "v": round(v_for_distance(min(d, 3.0)), 3)}
        return self._explore(mem, None, views)

    def _map_detour(self, mem: Memory, goal: tuple[float, float], why: str) -> dict | None:
        """With the way to the guide's goal shut: the map's candidate with the least walk to it plus straight line
        from it to the goal (frontier search with the goal as its heuristic), places I have stood on counting a
        little more, so that a detour is not walked back and forth."""
        best, best_cost = None, math.inf
        for c in self._map.candidates:
            if c.id in self._map.refused_candidates:
                continue
            p = self._ahead(mem, math.radians(c.bearing_deg), c.distance_m)
            walk = c.path_m if c.path_m is not None else c.distance_m
            been = min((math.dist(p, v) for v in mem.visited[:-1]), default=9.0)
            cost = walk + math.dist(p, goal) + (1.5 if been < 1.0 else 0.0)
            if cost < best_cost:
                best, best_cost = c, cost
        if best is None:
            return None
        return {"reasoning": f"{why}; a wall is in the way; by my map candidate C{best.id}, {best.distance_m:.1f} m "
                             f"{best.side}, is the shortest way round.",
                "counterfactual": f"C{best.id}: about {best_cost:.1f} m of walking to the goal from here that way.",
                "candidate": best.id}

    def _along_the_hallway(self, mem: Memory, views, visible, gd: float, gb: float, why: str) -> dict | None:
        """In a hallway, a goal off to its side lies in a room beside it: walk down the hallway the way the goal
        lies and take a door on the goal's side that is not past it (a hint is a direction, not a path)."""
        sentence = mem.plan[min(mem.phase, len(mem.plan) - 1)] if mem.plan else None
        in_hall = sentence is not None and sentence.kind in ("hall", "side_door")
        if mem.hall_axis is None or (not in_hall and self._inside_some_room(mem, views)):
            return None
        g_abs = wrap_angle(mem.yaw + gb)
        walk = mem.hall_axis if math.cos(g_abs - mem.hall_axis) >= 0 else wrap_angle(mem.hall_axis + math.pi)
        along_goal, across_goal = gd * math.cos(g_abs - walk), gd * math.sin(g_abs - walk)
        if abs(across_goal) < 1.5:
            return None  # the goal is down the hallway itself: straight on
        side = 1.0 if across_goal > 0 else -1.0
        doors = []
        for h, s, b, r in visible:
            rel = wrap_angle(mem.yaw + b - walk) * side  # > 0: toward the goal's side
            along_door = r * math.cos(mem.yaw + b - walk)
            if math.radians(35) <= rel <= math.radians(145) and along_goal - 2.5 <= along_door <= along_goal + 1.5:
                doors.append((abs(along_goal - along_door), h, s))
        side_word = "left" if side > 0 else "right"
        if doors:
            _, h, s = min(doors, key=lambda c: c[0])
            return self._door_target(h, s, f"{why}; it lies beyond the wall on my {side_word}, so through the door "
                                            "on that side.", beyond=2.5)
        if getattr(self, "_map", None) is not None and along_goal < 2.0:
            return None  # the goal lies across the hallway from here: my map's frontiers know the way round
        view, u = self._heading_to_view(math.degrees(wrap_angle(walk - mem.yaw)))
        if self._view_blocked(views, view, u) or self._stuck_on(view):
            return None
        return {"reasoning": f"{why}; it lies beyond the wall on my {side_word}, farther down the hallway: walking on "
                             f"to a door on that side.", "view": view, "u": round(u, 3),
                "v": round(v_for_distance(min(2.5, max(1.0, along_goal))), 3)}

    # ---- the map ---------------------------------------------------------------------------------
    def _door_by_map(self, mem: Memory, within_deg: float = 40.0) -> dict | None:
        """The map refused the point beyond the door I was heading for (a jamb right in front of me, floor it has
        not seen): its candidate opening nearest that door's direction instead, when one lies within
        ``within_deg`` of it; the door stays the one I head for (my door rules judge passing it)."""
        last = mem.last_answer or {}
        if last.get("_door") is None or last.get("view") is None:
            return None
        bearing = math.radians(last["view"]) + u_angle(last["u"])
        open_ = [c for c in self._map.candidates if c.id not in self._map.refused_candidates]
        best = min(open_, key=lambda c: abs(wrap_angle(math.radians(c.bearing_deg) - bearing)), default=None)
        if best is None or abs(wrap_angle(math.radians(best.bearing_deg) - bearing)) > math.radians(within_deg):
            return None
        return {"reasoning": f"{last.get('reasoning', 'Heading through the door.')} The map refused the point beyond "
                             f"it; taking candidate C{best.id}, the opening that way, {best.distance_m:.1f} m "
                             f"{best.side}.",
                "counterfactual": f"C{best.id}: through the door, {best.distance_m:.1f} m {best.side}.",
                "candidate": best.id, "_door": last["_door"]}

    # ---- helpers -------------------------------------------------------------------------------
    def _near_goal_object(self, views, label: str | None) -> bool:
        seen = self._best(views, label)
        return bool(seen and seen[1].percent >= 4)

    def _rejected_views(self, mem: Memory, views, label: str | None) -> set[int]:
        """Views whose goal-label object lies where I already found a look-alike."""
        out = set()
        if not mem.rejected or not label:
            return out
        for h, lst in views.items():
            for s in lst:
                if normalise_word(s.name) == label:
                    for dist in (1.0, 2.0, 3.0):
                        p = self._ahead(mem, math.radians(h) + u_angle(s.u), dist)
                        if any(math.dist(p, q) < 1.2 for q in mem.rejected):
                            out.add(h)
        return out

    def _advance(self, mem: Memory) -> None:
        mem.phase = min(mem.phase + 1, max(0, len(mem.plan) - 1))
        mem.steps_in_phase = 0
        mem.approached = None

    def _blocked_way(self, mem: Memory, heading: int, s: Seen) -> bool:
        """A walk from about here toward this door was stopped short before (my history says so): heading
        for it again gets nowhere. (Only the last step's view counts in ``_stuck_on``; a door picked again two
        steps later, after a try the other way, would otherwise loop.)"""
        bearing = math.radians(heading) + u_angle(door_column(s))
        p = self._ahead(mem, bearing, 0.5)
        return any(math.dist(p, b) < 0.35 for b in mem.blocked[-8:])

    def _stuck_on(self, heading: int) -> bool:
        """The last step walked toward this view and got almost nowhere."""
        lm = getattr(self, "_last_move", None)
        return lm is not None and lm[0] == heading and lm[1] < 0.3

    def _explore(self, mem: Memory, sentence: Sentence | None, views: dict[int, list[Seen]] | None = None,
                 avoid_goal_object: bool = False) -> dict:
        mem.approached = None
        wanted = VIEW_FOR_SIDE.get(sentence.side, 0) if sentence and sentence.side and mem.steps_in_phase <= 1 else 0
        reading = getattr(self, "_map", None)
        # (not the view whose point the map just refused)
        best = self._open_floor(mem, views, wanted, skip=reading.refused_view if reading is not None else None)
        if reading is not None and (best is None or best[2] < NEW_GROUND_M):
            # a GTA-style map: open floor in sight that leads to new ground first (as for the other agents), else
            # the map's candidate waypoints, which know the openings out of ground already walked
            pick = self._map_candidate(mem, sentence)
            if pick is not None:
                return pick
        if best is None:
            heading = 180 if self._stuck_on(0) else 0
            return {"reasoning": "I cannot see open floor; turning to look elsewhere.", "view": heading, "u": 0.5,
                    "v": v_for_distance(1.5)}
        heading, floor, _ = best
        why = (f"The instruction says to go {sentence.side}; walking into the open floor that way."
               if sentence and heading == wanted and heading != 0 else "Nothing from the instruction in sight; walking into the open floor.")
        return {"reasoning": why, "view": heading, "u": round(min(0.9, max(0.1, floor.u)), 3),
                "v": round(max(v_for_distance(3.0), floor.v - 0.12), 3)}

    def _open_floor(self, mem: Memory, views, wanted: int, skip: int | None = None) -> tuple[int, Seen, float] | None:
        """The view whose floor to walk into (the most of it, new ground, the side asked for, toward the guide's
        goal): (heading, its floor, how far its target lies from every place visited) or None."""
        best, best_score = None, -1e9
        for heading in (0, 90, 270, 180):
            floor = next((s for s in (views or {}).get(heading, []) if s.name == "floor"), None)
            if floor is None or self._stuck_on(heading) or heading == skip:
                continue
            target = self._ahead(mem, math.radians(heading) + u_angle(floor.u), 2.0)
            novelty = min((math.dist(target, p) for p in mem.visited[:-1]), default=3.0)
            score = (floor.percent + (15 if heading == wanted else 0) + (5 if heading == 0 else 0)
                     - (10 if heading == 180 else 0) + 6 * min(novelty, 2.0))
            if mem.goal_est is not None:
                _, gb = self._to_local(mem, mem.goal_est)
                score += 10 * math.cos(wrap_angle(math.radians(heading) + u_angle(floor.u) - gb))
            if score > best_score:
                best, best_score = (heading, floor, novelty), score
        return best

    def _map_candidate(self, mem: Memory, sentence: Sentence | None) -> dict | None:
        """The GTA map's candidate waypoint to explore toward (see :func:`choose_candidate`), or None."""
        side = sentence.side if sentence and sentence.side and mem.steps_in_phase <= 1 else None
        goal = None
        if mem.goal_seen_at is not None and math.dist(mem.goal_seen_at, (mem.x, mem.y)) < 1.0:
            mem.goal_seen_at = None  # where it stood, and no longer in sight: not there after all
        target = mem.goal_est if mem.goal_est is not None else mem.goal_seen_at
        if target is not None:
            goal = math.degrees(self._to_local(mem, target)[1])
        near = [p for p in mem.visited[:-1] if 0.3 < math.dist(p, (mem.x, mem.y)) < 3.0]
        bearings = [math.degrees(wrap_angle(math.atan2(p[1] - mem.y, p[0] - mem.x) - mem.yaw)) for p in near]
        why = (f"The instruction says to go {side};" if side else "Nothing from the instruction in sight;")
        return choose_candidate(self._map, side=side, goal_bearing_deg=goal, visited_bearings=bearings[-6:],
                                why=why + " exploring by my map.")

    def _go_to(self, mem: Memory, seen: tuple[int, Seen], label: str, why: str) -> dict:
        heading, s = seen
        mem.approached = label
        return {"reasoning": why, "view": heading, "u": round(s.u, 3), "v": round(floor_before(s), 3)}

    @staticmethod
    def _best(views: dict[int, list[Seen]], label: str | None, exclude: set[int] = frozenset()) -> tuple[int, Seen] | None:
        if not label:
            return None
        best = None
        for heading in (0, 90, 270, 180):  # prefer what is ahead, then the sides
            if heading in exclude:
                continue
            for s in views.get(heading, []):
                if normalise_word(s.name) == label and (best is None or s.percent > best[1].percent + (2 if heading else 0)):
                    best = (heading, s)
        return best

    @staticmethod
    def _heading_to_view(turn_deg: float) -> tuple[int, float]:
        """A turn (deg, left positive) -> the view that contains that direction and its u."""
        t = (turn_deg + 180.0) % 360.0 - 180.0
        for heading in (0, 90, 180, 270):
            rel = (t - heading + 180.0) % 360.0 - 180.0
            if abs(rel) <= 45.0:
                # u grows to the right: a direction to the left of the view centre has u < 0.5
                u = 0.5 - 0.5 * math.tan(math.radians(rel)) / TAN_HALF_HFOV
                return heading, float(min(0.95, max(0.05, u)))
        return 0, 0.5
