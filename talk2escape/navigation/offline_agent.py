"""The offline MLLM stand-in: a deterministic rule-based navigator that reads the same prompt a real
MLLM reads and answers in the same JSON.

What it sees is exactly the prompt: the instruction, the action history, any Navigation Assistance
block, and for each of the four views the list of recognised objects with their image positions
(the simulator's segmentation standing in for an MLLM's recognition). It never sees the goal
position, the reference path or the house layout. It remembers only its own previous prompts and
answers within the episode, as a chat-based MLLM would.

Policy, in order:
1. A fresh hint from the guide: "very close" -> approach the goal object if seen, else stop;
   otherwise turn the way the hint says and walk in that direction.
2. The instruction's final object is in view and the instruction has been followed far enough:
   walk to the floor in front of it; stop once it is close in front.
3. The next landmark of the instruction is in view: walk toward it.
4. A door on the side the current sentence names: walk through it.
5. Otherwise explore: the direction the current sentence says, else straight ahead.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field

from talk2escape.dialogue.assistance import parse_hint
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

_LABEL_RE = re.compile(r"([a-z][a-z ]*?) \(around u=([0-9.]+), v=([0-9.]+); u ([0-9.]+)-([0-9.]+); (\d+)% of the view\)")
_VIEW_RE = re.compile(r"^View (\d+) \(\w+\): Recognised objects: (.*)$", re.S)
_HISTORY_RE = re.compile(r"in the (\w+) view \((\d+)\)")

CAMERA_HEIGHT = 0.41  # m above the floor (what the robot's description says about its camera)
VFOV_DEG = 58.0
HFOV_DEG = 87.0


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
    landmarks: list[str]
    side: str | None  # left / right / around / straight
    is_goal: bool


@dataclass
class _Memory:
    instruction: str = ""
    plan: list[Sentence] = field(default_factory=list)
    phase: int = 0
    steps_in_phase: int = 0
    approached: str | None = None  # label walked toward at the last step
    last_hint_step: int | None = None
    hint_heading: int | None = None  # view to keep walking after a hint
    hint_steps_left: int = 0
    hint_far_m: float = 0.0  # the last hint said the goal is this far: do not stop before walking it
    travel_since_hint: float = 0.0
    steps: int = 0


def _norm(word: str) -> str:
    w = word.lower().strip()
    return SYNONYMS.get(w, w)


def parse_plan(instruction: str) -> list[Sentence]:
    sentences = [s.strip() for s in re.split(r"(?<=[.!?])\s+", instruction.strip()) if s.strip()]
    plan = []
    for i, s in enumerate(sentences):
        low = s.lower()
        words = re.findall(r"[a-z]+(?: machine)?", low)
        found = []
        for w in words:
            n = _norm(w)
            if n in KNOWN_OBJECTS and n not in found:
                found.append(n)
        side = None
        m = re.search(r"turn (left|right|around)", low) or re.search(r"door on your (left|right)", low)
        if m:
            side = m.group(1)
        elif "straight" in low:
            side = "straight"
        is_goal = low.startswith("stop") or i == len(sentences) - 1
        plan.append(Sentence(s, found, side, is_goal))
    return plan


def parse_prompt(prompt: Prompt) -> tuple[str, list[str], str, dict[int, list[Seen]]]:
    instruction, history, assistance = "", [], ""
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
        else:
            m = _VIEW_RE.match(t.strip())
            if m:
                heading = int(m.group(1))
                views[heading] = [Seen(g[0].strip(), float(g[1]), float(g[2]), float(g[3]), float(g[4]), float(g[5]))
                                  for g in _LABEL_RE.findall(m.group(2))]
    return instruction, history, assistance, views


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
        m = re.search(r"in the \w+ view \((\d+)\)(?:, travelled ([0-9.]+) m)?", line)
        if m:
            return int(m.group(1)), float(m.group(2) or 0.0)
        if "stop" in line.lower() or "stayed in place" in line.lower():
            return None
    return None


def v_for_distance(d: float) -> float:
    """Image row (normalised) where the floor at distance d appears in a level camera."""
    below = math.atan2(CAMERA_HEIGHT, max(d, 0.5))
    half = math.radians(VFOV_DEG / 2)
    return float(min(0.97, 0.5 + 0.5 * math.tan(below) / math.tan(half)))


class OfflineMllm:
    """Deterministic stand-in for an MLLM (backend ``offline``). One instance per episode."""

    name = "offline"
    model = "offline-rules-v1"

    def __init__(self, stop_percent: float = 12.0, approach_percent: float = 6.0, phase_patience: int = 2):
        self.stop_percent = stop_percent
        self.approach_percent = approach_percent
        self.phase_patience = phase_patience
        self.mem = _Memory()
        self.last_latency_s = 0.0

    def complete(self, prompt: Prompt) -> str:
        instruction, history, assistance, views = parse_prompt(prompt)
        if not views:
            return json.dumps({"reasoning": "No views in the prompt; holding.", "view": 0, "u": 0.5, "v": 0.9})
        mem = self.mem
        if instruction != mem.instruction:
            self.mem = mem = _Memory(instruction=instruction, plan=parse_plan(instruction))
        mem.steps += 1
        self._last_move = last_move(history)
        if self._last_move is not None:
            mem.travel_since_hint += self._last_move[1]
        answer = self._decide(mem, views, latest_hint(assistance))
        return json.dumps(answer)

    # ---- policy --------------------------------------------------------------------------------
    def _decide(self, mem: _Memory, views: dict[int, list[Seen]], hint) -> dict:
        goal = next((s for s in mem.plan if s.is_goal), mem.plan[-1] if mem.plan else None)
        goal_label = goal.landmarks[-1] if goal and goal.landmarks else None

        # 1. a new hint from the guide
        if hint is not None and hint[0] != mem.last_hint_step:
            mem.last_hint_step = hint[0]
            h = parse_hint(hint[1])
            if h is not None and h.very_close:
                seen = self._best(views, goal_label)
                if seen and seen[1].percent < self.stop_percent:
                    return self._go_to(mem, seen, goal_label, "The guide says I am very close; approaching the goal.")
                return {"reasoning": "The guide says I am very close to the goal; stopping.", "stop": True}
            if h is not None and h.turn_deg is not None:
                mem.phase = max(mem.phase, len(mem.plan) - 1)  # the guide overrides the instruction
                mem.steps_in_phase = 0
                view, u = self._heading_to_view(h.turn_deg)
                d = min(h.distance_m or 2.0, 2.5)
                mem.hint_heading, mem.hint_steps_left = 0, 1
                mem.hint_far_m = h.distance_m or 0.0
                mem.travel_since_hint = 0.0
                mem.approached = None
                return {"reasoning": f"Following the guide: turn {h.direction} about {h.angle_deg:.0f} degrees "
                                     f"and walk about {d:.1f} m.", "view": view, "u": u, "v": v_for_distance(d)}

        # 2. the goal object
        final_phase = mem.phase >= len(mem.plan) - 1
        seen_goal = self._best(views, goal_label)
        if goal_label and seen_goal and (final_phase or mem.phase >= len(mem.plan) - 2):
            heading, s = seen_goal
            near = heading == 0 and (s.percent >= self.stop_percent or mem.approached == goal_label and s.percent >= 4)
            # the guide said the goal is farther than what I have walked since: this one is not it
            doubt = mem.hint_far_m > 3.0 and mem.travel_since_hint < mem.hint_far_m - 2.5
            if near and not doubt:
                return {"reasoning": f"The {goal_label} is right in front of me; the instruction ends here.", "stop": True}
            if near and doubt:
                mem.approached = None
                return self._explore(mem, None, views)
            mem.phase = len(mem.plan) - 1
            return self._go_to(mem, seen_goal, goal_label, f"I can see the {goal_label} where the instruction ends.")

        # keep going the way the guide pointed for a step
        if mem.hint_steps_left > 0 and not self._stuck_on(0):
            mem.hint_steps_left -= 1
            mem.approached = None
            return {"reasoning": "Continuing in the direction the guide gave.", "view": 0, "u": 0.5, "v": v_for_distance(2.0)}

        if not mem.plan:
            return self._explore(mem, None, views)
        sentence = mem.plan[min(mem.phase, len(mem.plan) - 1)]
        # 3. the current sentence's landmarks (the first not yet reached)
        for label in sentence.landmarks:
            if label == "door":
                continue
            seen = self._best(views, label)
            if seen:
                if mem.approached == label and (seen[1].percent >= self.approach_percent or seen[0] != 0):
                    self._advance(mem)  # reached / passing it: next sentence
                    return self._decide_next(mem, views)
                return self._go_to(mem, seen, label, f"Heading to the {label} mentioned in: '{sentence.text}'")
        # 4. a door, when the sentence leaves or enters a room (on the named side if it names one)
        low = sentence.text.lower()
        if any(k in low for k in ("door", "walk out", "leave", "exit", "into the")):
            side_view = VIEW_FOR_SIDE.get(sentence.side or "", None)
            order = [h for h in (side_view, 0, 90, 270) if h is not None] if sentence.side in ("left", "right") else [0, 90, 270]
            for heading in dict.fromkeys(order):
                doors = [s for s in views.get(heading, []) if s.name == "door" and s.percent >= 1]
                if doors and not self._stuck_on(heading):
                    d = max(doors, key=lambda s: s.percent)
                    mem.steps_in_phase += 1
                    if d.percent >= 8 or mem.approached == "door":
                        self._advance(mem)  # at the door: through it, on to the next sentence
                    mem.approached = "door"
                    return {"reasoning": f"Heading for the door: '{sentence.text}'",
                            "view": heading, "u": d.u, "v": min(0.97, max(v_for_distance(2.0), d.v + 0.25))}
        mem.steps_in_phase += 1
        if mem.steps_in_phase > self.phase_patience:
            self._advance(mem)
        return self._explore(mem, sentence, views)

    def _decide_next(self, mem: _Memory, views) -> dict:
        return self._decide(mem, views, None)

    def _advance(self, mem: _Memory) -> None:
        mem.phase = min(mem.phase + 1, max(0, len(mem.plan) - 1))
        mem.steps_in_phase = 0
        mem.approached = None

    def _stuck_on(self, heading: int) -> bool:
        """The last step walked toward this view and got almost nowhere."""
        lm = getattr(self, "_last_move", None)
        return lm is not None and lm[0] == heading and lm[1] < 0.3

    def _explore(self, mem: _Memory, sentence: Sentence | None, views: dict[int, list[Seen]] | None = None) -> dict:
        mem.approached = None
        wanted = VIEW_FOR_SIDE.get(sentence.side, 0) if sentence and sentence.side and mem.steps_in_phase <= 1 else 0
        best, best_score = None, -1e9
        for heading in (0, 90, 270, 180):
            floor = next((s for s in (views or {}).get(heading, []) if s.name == "floor"), None)
            if floor is None or self._stuck_on(heading):
                continue
            score = floor.percent + (15 if heading == wanted else 0) + (5 if heading == 0 else 0) - (10 if heading == 180 else 0)
            if score > best_score:
                best, best_score = (heading, floor), score
        if best is None:
            heading = 180 if self._stuck_on(0) else 0
            return {"reasoning": "I cannot see open floor; turning to look elsewhere.", "view": heading, "u": 0.5,
                    "v": v_for_distance(1.5)}
        heading, floor = best
        why = (f"The instruction says to go {sentence.side}; walking into the open floor that way."
               if heading == wanted and heading != 0 else "Nothing from the instruction in sight; walking into the open floor.")
        return {"reasoning": why, "view": heading, "u": round(floor.u, 3),
                "v": round(max(v_for_distance(3.0), floor.v - 0.12), 3)}

    def _go_to(self, mem: _Memory, seen: tuple[int, Seen], label: str, why: str) -> dict:
        heading, s = seen
        mem.approached = label
        # aim at the floor just in front of the object's bottom edge
        v = min(0.97, s.v + 0.25 * (1.0 - s.v) + 0.05)
        return {"reasoning": why, "view": heading, "u": round(s.u, 3), "v": round(v, 3)}

    @staticmethod
    def _best(views: dict[int, list[Seen]], label: str | None) -> tuple[int, Seen] | None:
        if not label:
            return None
        best = None
        for heading in (0, 90, 270, 180):  # prefer what is ahead, then the sides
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
                u = 0.5 - 0.5 * math.tan(math.radians(rel)) / math.tan(math.radians(HFOV_DEG / 2))
                return heading, float(min(0.95, max(0.05, u)))
        return 0, 0.5
