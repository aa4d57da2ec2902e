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
import re
from dataclasses import dataclass, field

from talk2escape.navigation.assistance import parse_hint
from talk2escape.navigation.mllm.prompt import Prompt, TextBlock

# What the stand-in can "recognise" and name (an MLLM's vocabulary, not the scene's label table).
KNOWN_OBJECTS = (
    "sofa", "bed", "table", "chair", "fridge", "sink", "toilet", "plant", "bookshelf", "tv", "lamp",
    "door", "wardrobe", "desk", "counter", "stove", "bathtub", "basin", "painting", "rug", "cabinet",
    "nightstand", "shelf", "oven", "washing machine", "mirror",
)
SYNONYMS = {"television": "tv", "couch": "sofa", "doorway": "door", "picture": "painting", "bookcase": "bookshelf",
            "tub": "bathtub", "refrigerator": "fridge"}
VIEW_FOR_SIDE = {"left": 90, "right": 270, "around": 180, "back": 180, "straight": 0, "ahead": 0}
ROOM_WORDS = ("living room", "hallway", "bedroom", "kitchen", "bathroom", "office", "corridor", "room")
# What anyone takes to mark a room's kind (common sense, not the scene's tables): a toilet means a bathroom.
# Objects found in several kinds of room (sink, table, wardrobe, shelf, plant) mark none.
ROOM_SIGNS = {"bathroom": ("toilet", "bathtub"), "bedroom": ("bed", "nightstand"), "kitchen": ("fridge", "stove", "oven", "counter"),
              "office": ("desk",), "living room": ("sofa", "tv")}

_LABEL_RE = re.compile(r"([a-z][a-z ]*?) \(around u=([0-9.]+), v=([0-9.]+); u ([0-9.]+)-([0-9.]+); (\d+)% of the view\)")
_VIEW_RE = re.compile(r"^View (\d+) \(\w+\): Recognised objects: (.*)$", re.S)
_MOVE_RE = re.compile(r"u=([0-9.]+), v=([0-9.]+) in the \w+ view \((\d+)\)(?:, travelled ([0-9.]+) m)?"
                      r"(?:, turned ([0-9.]+) degrees (left|right))?")
_HERE_RE = re.compile(r"- P\d+: \((-?[0-9.]+), (-?[0-9.]+)\) \([^)]*you are here")
_HEADING_RE = re.compile(r"Your current heading: (-?[0-9.]+) degrees")

CAMERA_HEIGHT = 0.41  # m above the floor (what the robot's description says about its camera)
VFOV_DEG = 58.0
HFOV_DEG = 87.0
_TAN_H = math.tan(math.radians(HFOV_DEG / 2))
DOOR_WIDTH_M = 1.0  # a doorway is about a metre wide: what anyone looking at a door frame assumes


@dataclass
class Seen:
    name: str
    u: float
    v: float
    u_lo: float
    u_hi: float
    percent: float


@dataclass
class Sentence:
    text: str
    landmarks: list[str]  # objects to walk to / enter by (not the ones merely passed)
    passing: list[str]  # objects the route passes by
    side: str | None  # left / right / around / straight
    is_goal: bool
    kind: str  # leave | hall | side_door | into | toward | goal
    passing_side: str | None = None  # "passing the X on your left": the side X stays on as I pass it
    room: str | None = None  # the kind of room the sentence goes into ("into the office with the desk")


@dataclass
class _Memory:
    instruction: str = ""
    plan: list[Sentence] = field(default_factory=list)
    phase: int = 0
    steps_in_phase: int = 0
    steps: int = 0
    history_len: int = 0
    # own pose, dead-reckoned from its own answers (or read off the map), in its own frame
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    visited: list[tuple[float, float]] = field(default_factory=list)
    travel_dir: float | None = None  # direction (own frame) of my last real move
    last_answer: dict | None = None
    approached: str | None = None  # what the last step walked toward
    door_heading: int | None = None  # view of the door walked toward at the last step
    door_from: tuple[float, float] | None = None  # where I stood when I headed for that door
    door_bearing: float | None = None  # its direction then (own frame)
    # the guide
    last_hint_step: int | None = None
    goal_est: tuple[float, float] | None = None  # where the guide's last hint puts the goal
    hint_from: tuple[float, float] | None = None  # where I stood when I heard it
    hint_dist: float | None = None  # the distance it said
    # do the guide's hints point at one place? Two in a row that put the goal metres apart mean its distances
    # run along the way (around walls), not straight: a distance is then how far the goal is at most
    hints_straight: bool | None = None
    very_close: bool = False
    very_close_heard: int = 0  # "very close" hints so far: a repeated one means stop, never another approach
    pursue_steps: int = 0  # steps left to keep heading for the hinted goal estimate
    # my own map, in my own frame, from what I saw and where I walked (never the house's)
    doors: list[list[float]] = field(default_factory=list)  # [x, y, times seen] of door frames I saw
    blocked: list[tuple[float, float]] = field(default_factory=list)  # where a walk was stopped short
    # doors and objects found to be wrong
    entered_doors: list[tuple[float, float]] = field(default_factory=list)
    rejected: list[tuple[float, float]] = field(default_factory=list)
    wrong_room: bool = False  # inside a room the hint says is not the goal's: leave it
    hall_dir: float | None = None  # heading (own frame) to keep along the hallway after a wrong room
    hall_axis: float | None = None  # the direction (own frame) I last walked down a hallway in
    wrong_doors: list[tuple[float, float]] = field(default_factory=list)  # doors of rooms found to be wrong
    door_xy: tuple[float, float] | None = None  # where the door walked toward at the last step is (own frame)
    wrong_kind: str | None = None  # the kind of room I am leaving because it is not the instruction's
    # the last stretch: what it passes, and how long I have been walking up to the goal object
    passed: set[str] = field(default_factory=set)  # landmarks of the last stretch I have gone past
    passing_steps: int = 0  # steps spent walking past a landmark the route passes before its end
    goal_approaches: int = 0  # consecutive steps walking toward the goal object


def _norm(word: str) -> str:
    w = word.lower().strip()
    return SYNONYMS.get(w, w)


def _objects(text: str) -> list[str]:
    found = []
    for w in re.findall(r"[a-z]+(?: machine)?", text.lower()):
        n = _norm(w)
        if n in KNOWN_OBJECTS and n not in found:
            found.append(n)
    return found


def parse_plan(instruction: str) -> list[Sentence]:
    sentences = [s.strip() for s in re.split(r"(?<=[.!?])\s+", instruction.strip()) if s.strip()]
    plan = []
    for i, s in enumerate(sentences):
        low = s.lower()
        # "..., passing the X on your right and the Y ahead" -> X, Y are passed, not targets
        parts = re.split(r",?\s*passing\b", low, maxsplit=1)
        main, passed = parts[0], (parts[1] if len(parts) > 1 else "")
        passed = re.split(r"\band (?:stop|walk|go|turn)\b", passed)[0]
        landmarks = [o for o in _objects(main) if o != "door"]
        passing = [o for o in _objects(passed) if o not in landmarks]
        m_side = re.search(r"on your (left|right)", passed)
        passing_side = m_side.group(1) if m_side else None
        side = None
        m = re.search(r"door on your (left|right)", low) or re.search(r"turn (left|right|around)", low)
        if m:
            side = m.group(1)
        elif "straight" in low:
            side = "straight"
        is_goal = low.startswith("stop") or i == len(sentences) - 1
        if low.startswith("stop") or " stop " in low:
            kind = "goal"
        elif re.search(r"door on your (left|right)", low):
            kind = "side_door"
        elif re.search(r"\b(walk out of|leave|exit)\b", low):
            kind = "leave"
        elif "hallway" in low or "corridor" in low:
            kind = "hall"
        elif re.search(r"\binto the\b", low) or "doorway" in low:
            kind = "into"
        else:
            kind = "toward"
        room = None
        if kind in ("side_door", "into"):
            m_room = re.search(r"\binto the (?:\w+ )?(living room|bedroom|kitchen|bathroom|office)\b", low)
            room = m_room.group(1) if m_room else None
        plan.append(Sentence(s, landmarks, passing, side, is_goal, kind, passing_side, room))
    return plan


def parse_prompt(prompt: Prompt) -> tuple[str, list[str], str, dict[int, list[Seen]]]:
    instruction, history, assistance, _, views = parse_prompt_full(prompt)
    return instruction, history, assistance, views


def parse_prompt_full(prompt: Prompt):
    instruction, history, assistance, map_text = "", [], "", ""
    views: dict[int, list[Seen]] = {}
    for b in prompt.blocks:
        if not isinstance(b, TextBlock):
            continue
        t = b.text
        if t.startswith("## Instruction"):
            instruction = t.split("\n", 1)[1].strip()
        elif t.startswith("## History"):
            history = [ln for ln in t.splitlines()[1:] if re.match(r"^\d+\.", ln)]
        elif t.startswith("## Navigation Assistance"):
            assistance = t
        elif t.startswith("## Map of visited places"):
            map_text = t
        else:
            m = _VIEW_RE.match(t.strip())
            if m:
                heading = int(m.group(1))
                views[heading] = [Seen(g[0].strip(), float(g[1]), float(g[2]), float(g[3]), float(g[4]), float(g[5]))
                                  for g in _LABEL_RE.findall(m.group(2))]
    return instruction, history, assistance, map_text, views


def latest_hint(assistance: str) -> tuple[int, str] | None:
    """(step, hint text) of the most recent guide answer in the assistance block."""
    if not assistance:
        return None
    steps = [int(s) for s in re.findall(r"- Step (\d+)", assistance)]
    guides = re.findall(r'Guide: "([^"]*)"', assistance)
    if not steps or not guides:
        return None
    return steps[-1], guides[-1]


def last_move(history: list[str]) -> tuple[int, float] | None:
    """(view, metres travelled) of the most recent walking step in the history, if any."""
    for line in reversed(history):
        m = _MOVE_RE.search(line)
        if m:
            return int(m.group(3)), float(m.group(4) or 0.0)
        if "stop" in line.lower() or "stayed in place" in line.lower():
            return None
    return None


def _floor_before(s: Seen) -> float:
    """Image row (normalised) of the floor just in front of an object's bottom edge: where to walk to it."""
    return min(0.97, s.v + 0.25 * (1.0 - s.v) + 0.05)


def v_for_distance(d: float) -> float:
    """Image row (normalised) where the floor at distance d appears in a level camera."""
    below = math.atan2(CAMERA_HEIGHT, max(d, 0.5))
    half = math.radians(VFOV_DEG / 2)
    return float(min(0.97, 0.5 + 0.5 * math.tan(below) / math.tan(half)))


def u_angle(u: float) -> float:
    """Angle (rad, left positive) of image column u off the view's centre."""
    return math.atan((0.5 - u) * 2.0 * _TAN_H)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _door_column(s: Seen) -> float:
    """Image column (normalised) to walk through a door frame at: its middle, unless it spans half the view
    (then the label's own centre)."""
    return 0.5 * (s.u_lo + s.u_hi) if s.u_hi - s.u_lo < 0.5 else s.u


def _door_range(s: Seen) -> float | None:
    """Distance (m) to a door frame seen whole, from its apparent width (about a metre); None when it is cut
    by the image's edge or too thin to judge."""
    if s.u_lo <= 0.01 or s.u_hi >= 0.99:
        return None
    width = (s.u_hi - s.u_lo) * 2.0 * _TAN_H  # in tangent units at unit depth
    if width < 0.03:
        return None
    depth = min(7.0, max(0.7, DOOR_WIDTH_M / width))
    return depth / math.cos(u_angle(0.5 * (s.u_lo + s.u_hi)))


class OfflineMllm:
    """Deterministic stand-in for an MLLM (backend ``offline``). One instance per episode."""

    name = "offline"
    model = "offline-rules-v7"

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
        self.mem = _Memory()
        self.last_latency_s = 0.0

    def complete(self, prompt: Prompt) -> str:
        instruction, history, assistance, map_text, views = parse_prompt_full(prompt)
        if not views:
            return json.dumps({"reasoning": "No views in the prompt; holding.", "view": 0, "u": 0.5, "v": 0.9})
        mem = self.mem
        if instruction != mem.instruction:
            self.mem = mem = _Memory(instruction=instruction, plan=parse_plan(instruction))
        mem.steps += 1
        self._last_move = last_move(history) if len(history) > mem.history_len else None
        self._update_pose(mem, history, map_text)
        self._map_doors(mem, views)
        answer = self._decide(mem, views, latest_hint(assistance))
        mem.last_answer = answer
        mem.door_heading = answer.get("_door")
        if mem.door_heading is not None:
            mem.door_from = (mem.x, mem.y)
            mem.door_bearing = _wrap(mem.yaw + math.radians(answer["view"]) + u_angle(answer["u"]))
            r = answer.get("_door_r", 1.5)
            mem.door_xy = (mem.x + r * math.cos(mem.door_bearing), mem.y + r * math.sin(mem.door_bearing))
        else:
            mem.door_from = mem.door_bearing = None
        answer = {k: v for k, v in answer.items() if not k.startswith("_")}
        return json.dumps(answer)

    # ---- where am I (own frame) -------------------------------------------------------------------
    def _update_pose(self, mem: _Memory, history: list[str], map_text: str) -> None:
        if len(history) > mem.history_len and mem.last_answer is not None and not mem.last_answer.get("stop"):
            m = _MOVE_RE.search(history[-1])
            if m:
                u, view, d = float(m.group(1)), int(m.group(3)), float(m.group(4) or 0.0)
                bearing = mem.yaw + math.radians(view) + u_angle(u)
                mem.x += d * math.cos(bearing)
                mem.y += d * math.sin(bearing)
                if "obstacle ahead" in history[-1] or d < 0.4:  # something in the way, just beyond
                    mem.blocked.append((mem.x + 0.5 * math.cos(bearing), mem.y + 0.5 * math.sin(bearing)))
                if m.group(5) is not None:  # the history says how far I turned: my heading follows that
                    turned = math.radians(float(m.group(5))) * (1.0 if m.group(6) == "left" else -1.0)
                    mem.yaw = _wrap(mem.yaw + turned)
                elif d > 0.3 or view != 0:
                    mem.yaw = _wrap(bearing)  # the robot turns to face its target
        mem.history_len = len(history)
        here, head = _HERE_RE.search(map_text or ""), _HEADING_RE.search(map_text or "")
        if here and head:  # a map in the prompt: its (odometry) coordinates are better than my guess
            mem.x, mem.y, mem.yaw = float(here.group(1)), float(here.group(2)), math.radians(float(head.group(1)))
        if mem.visited:
            px, py = mem.visited[-1]
            if math.hypot(mem.x - px, mem.y - py) >= 0.6:
                mem.travel_dir = math.atan2(mem.y - py, mem.x - px)
        mem.visited.append((mem.x, mem.y))

    def _to_local(self, mem: _Memory, p: tuple[float, float]) -> tuple[float, float]:
        """(distance, bearing left-positive) of an own-frame point from where I stand."""
        dx, dy = p[0] - mem.x, p[1] - mem.y
        return math.hypot(dx, dy), _wrap(math.atan2(dy, dx) - mem.yaw)

    def _ahead(self, mem: _Memory, bearing: float, dist: float) -> tuple[float, float]:
        a = mem.yaw + bearing
        return mem.x + dist * math.cos(a), mem.y + dist * math.sin(a)

    def _guide_agrees(self, mem: _Memory, far: float | None) -> bool:
        """Could the goal be right here, by the guide's last hint? Yes without a hint or when its goal is near.
        When its hints run along the way (they do not agree on one place), its distance bounds how far the goal
        was from where I heard it, and past the first step the straight line it drew says little more."""
        if far is None or far <= self.far_goal_m:
            return True
        if mem.hints_straight is False and mem.hint_from is not None and mem.hint_dist is not None:
            walked = math.dist((mem.x, mem.y), mem.hint_from)
            return walked > 1.0 and walked <= mem.hint_dist + 1.0
        return False

    def _goal_far(self, mem: _Memory) -> float | None:
        """How far the guide's goal is from here (None without a directional hint)."""
        if mem.goal_est is None or mem.very_close:
            return None
        return self._to_local(mem, mem.goal_est)[0]

    # ---- policy --------------------------------------------------------------------------------
    def _decide(self, mem: _Memory, views: dict[int, list[Seen]], hint) -> dict:
        approaches, mem.goal_approaches = mem.goal_approaches, 0  # consecutive: any other step resets it
        goal = next((s for s in mem.plan if s.is_goal), mem.plan[-1] if mem.plan else None)
        goal_label = goal.landmarks[-1] if goal and goal.landmarks else (goal.passing[-1] if goal and goal.passing else None)

        # 1. a new hint from the guide
        if hint is not None and hint[0] != mem.last_hint_step:
            mem.last_hint_step = hint[0]
            h = parse_hint(hint[1])
            if h is not None and h.very_close:
                mem.very_close, mem.goal_est, mem.pursue_steps = True, (mem.x, mem.y), 0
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
                if mem.goal_est is not None and mem.hint_dist is not None:
                    # a straight-line guide's hints agree on the goal's place up to my own drift and its rounding
                    mem.hints_straight = math.dist(est, mem.goal_est) <= max(1.5, 0.25 * dist)
                mem.goal_est, mem.hint_from, mem.hint_dist = est, (mem.x, mem.y), dist
                mem.pursue_steps = self.pursue_patience
                mem.approached = None
                if dist > self.far_goal_m:
                    # the goal object close by, but the guide points elsewhere: a look-alike. If the
                    # guide points at the object, it is the right one and just a bit farther away.
                    seen = self._best(views, goal_label)
                    if seen and seen[1].percent >= 4:
                        bearing = math.radians(seen[0]) + u_angle(seen[1].u)
                        mem.wrong_room = abs(_wrap(bearing - turn)) > math.radians(60)
                    else:
                        mem.wrong_room = False
                if mem.wrong_room:  # a look-alike room: leaving it comes first (later steps: _leave_wrong_room)
                    mem.pursue_steps = 0
                return self._toward_goal(mem, views, f"The guide says the goal is {h.direction} about "
                                                      f"{h.angle_deg or 0:.0f} degrees, {dist:.1f} m away")

        if not mem.plan:
            return self._explore(mem, None, views)
        far = self._goal_far(mem)

        # 2. the goal object, once the route part is done (or the sentence walks right to it)
        sentence = mem.plan[min(mem.phase, len(mem.plan) - 1)]
        # the route is done when the instruction is, or when the guide's goal is right around here
        route_done = (sentence.kind in ("goal", "toward") or mem.phase >= len(mem.plan) - 1
                      or (far is not None and far <= self.far_goal_m))
        seen_goal = self._best(views, goal_label, exclude=self._rejected_views(mem, views, goal_label))
        if goal_label and seen_goal and route_done and not mem.wrong_room:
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
            if (near or beside or reached) and guide_agrees:
                where = "right in front of me" if near else ("right beside me" if beside else "here, as close as I get")
                return {"reasoning": f"The {goal_label} is {where}; the instruction ends here.", "stop": True}
            if near:
                # the guide said the goal is farther: a look-alike room; go back out and on
                mem.rejected.append(self._ahead(mem, 0.0, 1.0))
                mem.wrong_room = True
            else:
                mem.phase = len(mem.plan) - 1
                mem.goal_approaches = approaches + 1
                return self._go_to(mem, seen_goal, goal_label, f"I can see the {goal_label} where the instruction ends.")

        # a room of another kind than the one the instruction goes into (a toilet when it names the office)
        # (not once the guide has said I am very close: then the goal is in this room, whatever it looks like)
        if not mem.wrong_room and not mem.very_close and goal_label and not self._best(views, goal_label):
            other = self._other_kind_of_room(mem, views)
            if other is not None:
                mem.wrong_room, mem.wrong_kind = True, other
                mem.rejected.append((mem.x, mem.y))
                mem.entered_doors.append((mem.x, mem.y))
        if mem.wrong_room:
            return self._leave_wrong_room(mem, views, far)

        # the guide's goal, a few steps after the hint: still heading for it (my own estimate, in my frame)
        if mem.pursue_steps > 0 and far is not None and far > self.far_goal_m:
            mem.pursue_steps -= 1
            return self._toward_goal(mem, views, f"Still heading for where the guide said the goal is, "
                                                 f"about {far:.1f} m from here by my own reckoning")
        mem.pursue_steps = 0

        # 3. the current sentence
        if sentence.kind in ("leave", "into"):
            return self._through_door(mem, sentence, views)
        if sentence.kind in ("hall", "side_door"):
            nxt = mem.plan[mem.phase + 1] if mem.phase + 1 < len(mem.plan) else None
            if sentence.kind == "hall":
                if mem.steps_in_phase == 0 and sentence.side in ("left", "right"):
                    mem.steps_in_phase += 1
                    return self._turn_to_open(mem, views, VIEW_FOR_SIDE[sentence.side], "Turning into the hallway.")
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

    def _unpassed(self, mem: _Memory, views) -> dict | None:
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
                front = next((s for s in views.get(0, []) if _norm(s.name) == label), None)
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
                                     f"('{s_.text}').", "view": 0, "u": round(u, 3), "v": round(_floor_before(front), 3)}
        return None

    # ---- the guide's goal: a direction to a place, not a path -------------------------------------
    def _toward_goal(self, mem: _Memory, views, why: str) -> dict:
        """Head for the hinted goal through the free space and the doors I know: a door that way if I see
        one; straight on if that way is open; else the door (seen now or remembered) that makes the
        shortest detour; else the open floor nearest that direction."""
        gd, gb = self._to_local(mem, mem.goal_est)
        visible = []
        for h, s in self._doors(views, (0, 90, 270, 180)):
            if self._stuck_on(h) or self._wrong_door(mem, h, s):
                continue
            b = math.radians(h) + u_angle(0.5 * (s.u_lo + s.u_hi))
            r = _door_range(s) or 2.0
            # not the door I am standing in, nor one a walk of mine failed to reach
            if r > 0.9 and not self._blocked_on(mem, b, min(r, 2.5)):
                visible.append((h, s, b, r))
        on_the_way = [c for c in visible if abs(_wrap(c[2] - gb)) < math.radians(35) and c[3] < gd + 1.0]
        if on_the_way:
            h, s, _, _ = min(on_the_way, key=lambda c: abs(_wrap(c[2] - gb)))
            return self._door_target(h, s, f"{why}; there is a door that way, going through it.", beyond=2.5)
        detour = self._along_the_hallway(mem, views, visible, gd, gb, why)
        if detour is not None:
            return detour
        view, u = self._heading_to_view(math.degrees(gb))
        if not (self._view_blocked(views, view, u) or self._stuck_on(view) or self._blocked_on(mem, gb, min(gd, 2.5))
                or self._through_wrong_door(mem, gb, min(gd, 2.5))):
            return {"reasoning": f"{why}; the way there looks open.", "view": view, "u": round(u, 3),
                    "v": round(v_for_distance(min(gd, 2.5)), 3)}
        goal = mem.goal_est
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

    def _along_the_hallway(self, mem: _Memory, views, visible, gd: float, gb: float, why: str) -> dict | None:
        """In a hallway, a goal off to its side lies in a room beside it: walk down the hallway the way the goal
        lies and take a door on the goal's side that is not past it (a hint is a direction, not a path)."""
        sentence = mem.plan[min(mem.phase, len(mem.plan) - 1)] if mem.plan else None
        in_hall = sentence is not None and sentence.kind in ("hall", "side_door")
        if mem.hall_axis is None or (not in_hall and self._inside_some_room(mem, views)):
            return None
        g_abs = _wrap(mem.yaw + gb)
        walk = mem.hall_axis if math.cos(g_abs - mem.hall_axis) >= 0 else _wrap(mem.hall_axis + math.pi)
        along_goal, across_goal = gd * math.cos(g_abs - walk), gd * math.sin(g_abs - walk)
        if abs(across_goal) < 1.5:
            return None  # the goal is down the hallway itself: straight on
        side = 1.0 if across_goal > 0 else -1.0
        doors = []
        for h, s, b, r in visible:
            rel = _wrap(mem.yaw + b - walk) * side  # > 0: toward the goal's side
            along_door = r * math.cos(mem.yaw + b - walk)
            if math.radians(35) <= rel <= math.radians(145) and along_goal - 2.5 <= along_door <= along_goal + 1.5:
                doors.append((abs(along_goal - along_door), h, s))
        side_word = "left" if side > 0 else "right"
        if doors:
            _, h, s = min(doors, key=lambda c: c[0])
            return self._door_target(h, s, f"{why}; it lies beyond the wall on my {side_word}, so through the door "
                                            "on that side.", beyond=2.5)
        view, u = self._heading_to_view(math.degrees(_wrap(walk - mem.yaw)))
        if self._view_blocked(views, view, u) or self._stuck_on(view):
            return None
        return {"reasoning": f"{why}; it lies beyond the wall on my {side_word}, farther down the hallway: walking on "
                             f"to a door on that side.", "view": view, "u": round(u, 3),
                "v": round(v_for_distance(min(2.5, max(1.0, along_goal))), 3)}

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
    def _on_line(mem: _Memory, points, bearing: float, dist: float, half_width: float) -> bool:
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

    def _blocked_on(self, mem: _Memory, bearing: float, dist: float) -> bool:
        """A place where a walk of mine was stopped short lies on the straight line that way."""
        return self._on_line(mem, mem.blocked, bearing, dist, 0.7)

    def _through_wrong_door(self, mem: _Memory, bearing: float, dist: float) -> bool:
        """The straight line that way goes through the door of a room I found to be the wrong one."""
        return self._on_line(mem, mem.wrong_doors, bearing, dist, 0.9)

    def _map_doors(self, mem: _Memory, views) -> None:
        """Door frames I see now, placed in my own frame (range from their apparent width), merged with the
        ones seen before."""
        for h, s in self._doors(views, (0, 90, 270, 180)):
            r = _door_range(s)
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
        u = _door_column(s)
        return {"reasoning": why, "view": heading, "u": round(min(0.97, max(0.03, u)), 3),
                "v": round(v_for_distance(beyond), 3), "_door": heading, "_door_r": _door_range(s) or 1.5}

    def _passed_door(self, mem: _Memory, views, min_travel: float = 1.0) -> bool:
        """Walked toward the door of the last step and it is no longer ahead that way: through it."""
        if mem.door_from is None or mem.door_bearing is None:
            return False
        dx, dy = mem.x - mem.door_from[0], mem.y - mem.door_from[1]
        if math.hypot(dx, dy) < min_travel or math.cos(math.atan2(dy, dx) - mem.door_bearing) < 0.5:
            return False
        for h, s in self._doors(views, (0, 90, 270, 180), 2.0):
            if abs(_wrap(mem.yaw + math.radians(h) + u_angle(s.u) - mem.door_bearing)) < math.radians(35):
                return False  # still ahead
        return True

    def _through_door(self, mem: _Memory, sentence: Sentence, views) -> dict:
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
                score += 6 * math.cos(_wrap(db - gb))
            cands.append((score, h, s))
        if cands:
            _, h, s = max(cands, key=lambda c: c[0])
            return self._door_target(h, s, f"Heading through the door: '{sentence.text}'")
        return self._explore(mem, sentence, views)

    def _wrong_door(self, mem: _Memory, heading: int, s: Seen) -> bool:
        """This door is one I came out of, having found its room the wrong one."""
        if not mem.wrong_doors:
            return False
        p = self._ahead(mem, math.radians(heading) + u_angle(0.5 * (s.u_lo + s.u_hi)), _door_range(s) or 1.5)
        return any(math.dist(p, q) < 1.3 for q in mem.wrong_doors)

    def _near_entered(self, mem: _Memory, heading: int, s: Seen) -> bool:
        """A door in this direction is one I already went through into a wrong room."""
        if not mem.rejected or not mem.entered_doors:
            return False
        p = self._ahead(mem, math.radians(heading) + u_angle(s.u), 1.5)
        return any(math.dist(p, q) < 1.3 for q in mem.entered_doors[-1:]) and not mem.wrong_room

    def _side_door(self, mem: _Memory, sentence: Sentence, views, far: float | None) -> dict:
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
                rel = _wrap(mem.yaw + math.radians(h) + u_angle(d.u) - walk) * sign  # > 0: toward the side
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

    def _walk_hall(self, mem: _Memory, views, why: str) -> dict:
        """Keep going along the open floor ahead (the hallway), or the way I decided to go."""
        if mem.hall_dir is not None:
            rel = _wrap(mem.hall_dir - mem.yaw)
            if abs(rel) > math.radians(50):
                view, u = self._heading_to_view(math.degrees(rel))
                return {"reasoning": why, "view": view, "u": u, "v": v_for_distance(2.0)}
        if mem.travel_dir is not None:
            if not self._inside_some_room(mem, views):
                mem.hall_axis = mem.travel_dir
            rel = math.degrees(_wrap(mem.travel_dir - mem.yaw))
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

    def _turn_to_open(self, mem: _Memory, views, heading: int, why: str) -> dict:
        floor = next((s for s in views.get(heading, []) if s.name == "floor"), None)
        mem.hall_axis = _wrap(mem.yaw + math.radians(heading))  # the hallway I turn into runs this way
        u = floor.u if floor else 0.5
        return {"reasoning": why, "view": heading, "u": round(min(0.9, max(0.1, u)), 3), "v": round(v_for_distance(2.5), 3)}

    @staticmethod
    def _beyond_door(mem: _Memory) -> bool:
        """My position is past the door I last walked toward (along the line I walked it on)."""
        if mem.door_from is None or mem.door_bearing is None or mem.door_xy is None:
            return False
        dx, dy = mem.x - mem.door_from[0], mem.y - mem.door_from[1]
        along = dx * math.cos(mem.door_bearing) + dy * math.sin(mem.door_bearing)
        return along >= math.dist(mem.door_from, mem.door_xy) + 0.3

    def _leave_wrong_room(self, mem: _Memory, views, far: float | None) -> dict:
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
                            axis = _wrap(axis + math.pi)
                    mem.hall_dir = axis
                elif mem.goal_est is not None:
                    gd, gb = self._to_local(mem, mem.goal_est)
                    along = round(gb / (math.pi / 2)) * (math.pi / 2)
                    mem.hall_dir = _wrap(mem.yaw + (along if abs(_wrap(gb - along)) < math.radians(60) else 0.0))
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
                score += 2 * math.cos(_wrap(math.radians(h) + u_angle(s.u) - gb))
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
            return self._door_target(h, s, why, beyond=(_door_range(s) or 1.5) + 0.8)
        return self._explore(mem, None, views, avoid_goal_object=True)

    # ---- rooms ---------------------------------------------------------------------------------
    def _room_signs(self, mem: _Memory, views) -> dict[str, float]:
        """Kinds of room whose marks (a toilet, a bed) are around me: kind -> summed share of the views, counted
        when the marks are in two views or one fills a fifth of a view (a room seen through its door from the
        hallway shows its marks in one view, framed small). Marks lying where I already found a wrong room
        (seen back through its door) do not count."""
        out: dict[str, float] = {}
        where: dict[str, set[int]] = {}
        biggest: dict[str, float] = {}
        for h, lst in views.items():
            for s in lst:
                name = _norm(s.name)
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

    def _target_room(self, mem: _Memory) -> tuple[int, str] | None:
        """(plan index, kind) of the room the instruction goes into."""
        for i in range(len(mem.plan) - 1, -1, -1):
            if mem.plan[i].room:
                return i, mem.plan[i].room
        return None

    def _inside_some_room(self, mem: _Memory, views) -> bool:
        return any(v >= 8.0 for v in self._room_signs(mem, views).values())

    def _other_kind_of_room(self, mem: _Memory, views) -> str | None:
        """Past the instruction's door, standing among the marks of another kind of room and seeing none of the
        named room's: not the room the instruction goes into."""
        target = self._target_room(mem)
        if target is None or mem.phase < target[0]:
            return None
        if any(_norm(o.name) in ROOM_SIGNS[target[1]] for lst in views.values() for o in lst):
            return None  # a mark of the named room in sight
        signs = self._room_signs(mem, views)
        kind, share = max(((k, v) for k, v in signs.items()), key=lambda kv: kv[1], default=(None, 0.0))
        return kind if share >= 12.0 else None

    # ---- helpers -------------------------------------------------------------------------------
    def _near_goal_object(self, views, label: str | None) -> bool:
        seen = self._best(views, label)
        return bool(seen and seen[1].percent >= 4)

    def _rejected_views(self, mem: _Memory, views, label: str | None) -> set[int]:
        """Views whose goal-label object lies where I already found a look-alike."""
        out = set()
        if not mem.rejected or not label:
            return out
        for h, lst in views.items():
            for s in lst:
                if _norm(s.name) == label:
                    for dist in (1.0, 2.0, 3.0):
                        p = self._ahead(mem, math.radians(h) + u_angle(s.u), dist)
                        if any(math.dist(p, q) < 1.2 for q in mem.rejected):
                            out.add(h)
        return out

    def _advance(self, mem: _Memory) -> None:
        mem.phase = min(mem.phase + 1, max(0, len(mem.plan) - 1))
        mem.steps_in_phase = 0
        mem.approached = None

    def _blocked_way(self, mem: _Memory, heading: int, s: Seen) -> bool:
        """A walk from about here toward this door was stopped short before (my history says so): heading
        for it again gets nowhere. (Only the last step's view counts in ``_stuck_on``; a door picked again two
        steps later, after a try the other way, would otherwise loop.)"""
        bearing = math.radians(heading) + u_angle(_door_column(s))
        p = self._ahead(mem, bearing, 0.5)
        return any(math.dist(p, b) < 0.35 for b in mem.blocked[-8:])

    def _stuck_on(self, heading: int) -> bool:
        """The last step walked toward this view and got almost nowhere."""
        lm = getattr(self, "_last_move", None)
        return lm is not None and lm[0] == heading and lm[1] < 0.3

    def _explore(self, mem: _Memory, sentence: Sentence | None, views: dict[int, list[Seen]] | None = None,
                 avoid_goal_object: bool = False) -> dict:
        mem.approached = None
        wanted = VIEW_FOR_SIDE.get(sentence.side, 0) if sentence and sentence.side and mem.steps_in_phase <= 1 else 0
        best, best_score = None, -1e9
        for heading in (0, 90, 270, 180):
            floor = next((s for s in (views or {}).get(heading, []) if s.name == "floor"), None)
            if floor is None or self._stuck_on(heading):
                continue
            target = self._ahead(mem, math.radians(heading) + u_angle(floor.u), 2.0)
            novelty = min((math.dist(target, p) for p in mem.visited[:-1]), default=3.0)
            score = (floor.percent + (15 if heading == wanted else 0) + (5 if heading == 0 else 0)
                     - (10 if heading == 180 else 0) + 6 * min(novelty, 2.0))
            if mem.goal_est is not None:
                _, gb = self._to_local(mem, mem.goal_est)
                score += 10 * math.cos(_wrap(math.radians(heading) + u_angle(floor.u) - gb))
            if score > best_score:
                best, best_score = (heading, floor), score
        if best is None:
            heading = 180 if self._stuck_on(0) else 0
            return {"reasoning": "I cannot see open floor; turning to look elsewhere.", "view": heading, "u": 0.5,
                    "v": v_for_distance(1.5)}
        heading, floor = best
        why = (f"The instruction says to go {sentence.side}; walking into the open floor that way."
               if sentence and heading == wanted and heading != 0 else "Nothing from the instruction in sight; walking into the open floor.")
        return {"reasoning": why, "view": heading, "u": round(min(0.9, max(0.1, floor.u)), 3),
                "v": round(max(v_for_distance(3.0), floor.v - 0.12), 3)}

    def _go_to(self, mem: _Memory, seen: tuple[int, Seen], label: str, why: str) -> dict:
        heading, s = seen
        mem.approached = label
        return {"reasoning": why, "view": heading, "u": round(s.u, 3), "v": round(_floor_before(s), 3)}

    @staticmethod
    def _best(views: dict[int, list[Seen]], label: str | None, exclude: set[int] = frozenset()) -> tuple[int, Seen] | None:
        if not label:
            return None
        best = None
        for heading in (0, 90, 270, 180):  # prefer what is ahead, then the sides
            if heading in exclude:
                continue
            for s in views.get(heading, []):
                if _norm(s.name) == label and (best is None or s.percent > best[1].percent + (2 if heading else 0)):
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
                u = 0.5 - 0.5 * math.tan(math.radians(rel)) / _TAN_H
                return heading, float(min(0.95, max(0.05, u)))
        return 0, 0.5
