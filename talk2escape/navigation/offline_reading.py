"""What the offline stand-in reads from its prompt: the instruction's sentences, the recognised objects
of each view with their image positions, the guide's latest hint and its own last move, and the small
geometry that turns an image position into a bearing and a distance on the floor."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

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
MOVE_RE = re.compile(r"u=([0-9.]+), v=([0-9.]+) in the \w+ view \((\d+)\)(?:, travelled ([0-9.]+) m)?"
                      r"(?:, turned ([0-9.]+) degrees (left|right))?")
HERE_RE = re.compile(r"- P\d+: \((-?[0-9.]+), (-?[0-9.]+)\) \([^)]*you are here")
HEADING_RE = re.compile(r"Your current heading: (-?[0-9.]+) degrees")

CAMERA_HEIGHT = 0.41  # m above the floor (what the robot's description says about its camera)
VFOV_DEG = 58.0
HFOV_DEG = 87.0
TAN_HALF_HFOV = math.tan(math.radians(HFOV_DEG / 2))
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
class Memory:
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
    stuck_steps: int = 0  # GTA-style map: consecutive steps whose last two walks got nowhere
    approached: str | None = None  # what the last step walked toward
    door_heading: int | None = None  # view of the door walked toward at the last step
    door_from: tuple[float, float] | None = None  # where I stood when I headed for that door
    door_bearing: float | None = None  # its direction then (own frame)
    # the guide
    last_hint_step: int | None = None
    goal_est: tuple[float, float] | None = None  # where the guide's last hint puts the goal (or its way's leg end)
    leg_beyond: float | None = None  # a hint that told the way: how much farther the goal is past the leg's end
    leg_done: bool = False  # and I have been to the leg's end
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
    room_dest: tuple[float, float] | None = None  # where my GTA map has the instruction's room (a look-alike left)
    mapped: list = field(default_factory=list)  # [name, x, y] of every object my GTA map's lists have shown me
    room_steps: int = 0  # steps spent heading there
    # the last stretch: what it passes, and how long I have been walking up to the goal object
    passed: set[str] = field(default_factory=set)  # landmarks of the last stretch I have gone past
    passing_steps: int = 0  # steps spent walking past a landmark the route passes before its end
    goal_approaches: int = 0  # consecutive steps walking toward the goal object
    goal_seen_at: tuple[float, float] | None = None  # where I last saw the goal object (own frame; GTA's map)


def normalise_word(word: str) -> str:
    w = word.lower().strip()
    return SYNONYMS.get(w, w)


def _objects(text: str) -> list[str]:
    found = []
    for w in re.findall(r"[a-z]+(?: machine)?", text.lower()):
        n = normalise_word(w)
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
        elif t.startswith("## Map"):  # MapGPT's map of visited places, or the GTA-style map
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
        m = MOVE_RE.search(line)
        if m:
            return int(m.group(3)), float(m.group(4) or 0.0)
        if "stop" in line.lower() or "stayed in place" in line.lower():
            return None
    return None


def floor_before(s: Seen) -> float:
    """Image row (normalised) of the floor just in front of an object's bottom edge: where to walk to it."""
    return min(0.97, s.v + 0.25 * (1.0 - s.v) + 0.05)


def v_for_distance(d: float) -> float:
    """Image row (normalised) where the floor at distance d appears in a level camera."""
    below = math.atan2(CAMERA_HEIGHT, max(d, 0.5))
    half = math.radians(VFOV_DEG / 2)
    return float(min(0.97, 0.5 + 0.5 * math.tan(below) / math.tan(half)))


def distance_for_v(v: float, far_m: float = 6.0) -> float:
    """Distance (m) of the floor at image row v in a level camera (the inverse of :func:`v_for_distance`); rows
    at or above the horizon read as ``far_m``."""
    half = math.radians(VFOV_DEG / 2)
    below = math.atan((v - 0.5) * 2.0 * math.tan(half))
    return float(min(far_m, CAMERA_HEIGHT / math.tan(below))) if below > 1e-3 else far_m


def u_angle(u: float) -> float:
    """Angle (rad, left positive) of image column u off the view's centre."""
    return math.atan((0.5 - u) * 2.0 * TAN_HALF_HFOV)


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def door_column(s: Seen) -> float:
    """Image column (normalised) to walk through a door frame at: its middle, unless it spans half the view
    (then the label's own centre)."""
    return 0.5 * (s.u_lo + s.u_hi) if s.u_hi - s.u_lo < 0.5 else s.u


def door_range(s: Seen) -> float | None:
    """Distance (m) to a door frame seen whole, from its apparent width (about a metre); None when it is cut
    by the image's edge or too thin to judge."""
    if s.u_lo <= 0.01 or s.u_hi >= 0.99:
        return None
    width = (s.u_hi - s.u_lo) * 2.0 * TAN_HALF_HFOV  # in tangent units at unit depth
    if width < 0.03:
        return None
    depth = min(7.0, max(0.7, DOOR_WIDTH_M / width))
    return depth / math.cos(u_angle(0.5 * (s.u_lo + s.u_hi)))
