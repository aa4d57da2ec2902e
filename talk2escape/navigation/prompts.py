"""Navigation prompts for the two base agents, from plain data.

Block order (both agents)::

    instruction
    [topological map of visited places]        MapGPT-style only
    history of actions so far
    [Navigation Assistance]                    only when there were dialogue exchanges
    the four current views: caption + visible labels, then the gridded image, 0/90/180/270
    answer-format reminder

The Navigation Assistance block therefore always sits between the history and the current views,
as in the paper. The answer format is :data:`talk2escape.navigation.mllm.schema.ANSWER_FORMAT`, the
same text the parser's examples are checked against.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence, Union

from talk2escape.navigation.mllm.prompt import ImageBlock, Prompt, TextBlock
from talk2escape.navigation.mllm.schema import ANSWER_FORMAT, VIEW_HEADINGS, VIEW_NAMES, NavAnswer

INSTRUCTION_TITLE = "## Instruction"
MAP_TITLE = "## Map of visited places"
HISTORY_TITLE = "## History"
ASSISTANCE_TITLE = "## Navigation Assistance"
VIEWS_TITLE = "## Current views"
ANSWER_TITLE = "## Your answer"

SYSTEM_RULES = f"""You are the navigation brain of a Unitree Go2 quadruped robot indoors. You follow a natural-language
instruction step by step. At each step a camera on the robot's back turns to four headings and you get
four images of the surroundings:
- view 0: front (the robot's current heading)
- view 90: left (90 degrees counter-clockwise)
- view 180: back
- view 270: right (90 degrees clockwise)
Each image has a coordinate grid drawn on it: u runs from 0.0 at the left edge to 1.0 at the right edge
(labels along the top), v from 0.0 at the top edge to 1.0 at the bottom edge (labels along the left).
Below each view you also get the names of the objects a recognition system sees in it, with their
approximate positions in the same u, v coordinates.
You choose where the robot walks next by picking ONE point in ONE view; the robot walks to the floor
point you picked (a point far away is shortened to a reachable one; walls and furniture are avoided).
Rules:
- Follow the instruction in order; use the history to know which parts are already done.
- Prefer points on visible floor, doorways and corridors; pick the floor just in front of a landmark.
- To turn around or go sideways, pick a point in the back or side view; do not stand still.
- If Navigation Assistance is given, trust the most recent hint over your own guesses.
- Stop only when you are at the place where the instruction ends.
{ANSWER_FORMAT}"""

# Chain-of-Thought (navigation.reasoning=cot): the model thinks aloud before its JSON (the parser takes the
# JSON after the prose)
COT_RULE = """Think step by step before you answer: (1) which parts of the instruction are done, (2) which part
comes next and what it asks for, (3) what the views show that matters for it, (4) your decision. Write these
thoughts as plain text first, then the JSON object on its own line."""
COT_REQUEST = "Think step by step in plain text first, then give one JSON object as described in the rules."

AgentKind = Literal["navgpt", "mapgpt"]
Assistance = Union[str, Sequence[tuple[str, Union[str, None]]], None]


@dataclass(frozen=True)
class PromptView:
    """One current view as the prompt builder needs it."""

    heading: int  # 0, 90, 180, 270
    png: bytes  # the image with its grid already drawn (perception.prompt_views.grid_view_png)
    labels: Sequence[str] = ()  # visible labels, as text (e.g. str(VisibleLabel))


ViewInput = Union[PromptView, tuple[int, bytes, Sequence[str]]]


def _as_view(v: ViewInput) -> PromptView:
    if isinstance(v, PromptView):
        return v
    heading, png, labels = v
    return PromptView(int(heading), png, tuple(str(l) for l in labels))


def view_caption(heading: int) -> str:
    return f"View {heading} ({VIEW_NAMES[heading]}):"


def format_history(history: Sequence[str]) -> str:
    if not history:
        return f"{HISTORY_TITLE}\nNo actions yet: this is the first step."
    lines = [HISTORY_TITLE, "What you did so far, oldest first:"]
    lines += [f"{i}. {h.strip()}" for i, h in enumerate(history, start=1)]
    return "\n".join(lines)


def format_assistance(assistance: Assistance) -> str:
    """The Navigation Assistance block ('' when there is nothing to say).

    ``assistance`` is either an already formatted block (e.g. from
    ``talk2escape.navigation.assistance.format_navigation_assistance``) or (question, hint) pairs.
    """
    if not assistance:
        return ""
    if isinstance(assistance, str):
        text = assistance.strip()
        if not text:
            return ""
        return text if ASSISTANCE_TITLE in text else f"{ASSISTANCE_TITLE}\n{text}"
    lines = [ASSISTANCE_TITLE,
             "You asked a guide for help. The guide knows where the goal is; trust the most recent answer."]
    pairs = list(assistance)
    for i, (question, hint) in enumerate(pairs, start=1):
        latest = " (most recent)" if i == len(pairs) else ""
        lines.append(f"Exchange {i}{latest}:")
        lines.append(f'  You asked: "{question.strip()}"')
        lines.append(f'  Guide: "{hint.strip()}"' if hint else "  Guide: (no answer)")
    return "\n".join(lines)


def format_labels(labels: Sequence[str]) -> str:
    if not labels:
        return "Recognised objects: none."
    return "Recognised objects: " + "; ".join(str(l) for l in labels) + "."


def format_topological_map(
    nodes: Sequence[tuple[int, float, float]],
    edges: Sequence[tuple[int, int]] = (),
    current: int | None = None,
    visits: dict[int, int] | None = None,
    heading_deg: float | None = None,
) -> str:
    """A text map of visited places: node ids with odometry-frame x, y (m), edges, where you are.

    ``heading_deg`` (the robot's current heading in the same frame, counter-clockwise from +x) lets
    the model relate the map to the views.
    """
    lines = [MAP_TITLE]
    if not nodes:
        lines.append("No places visited yet.")
        return "\n".join(lines)
    lines.append("Places you have visited (x, y in metres in a fixed frame; x forward at the start, y to its left):")
    for nid, x, y in nodes:
        extra = []
        if visits and visits.get(nid, 0) > 1:
            extra.append(f"visited {visits[nid]} times")
        if current is not None and nid == current:
            extra.append("you are here")
        suffix = f" ({', '.join(extra)})" if extra else ""
        lines.append(f"- P{nid}: ({x:.1f}, {y:.1f}){suffix}")
    if edges:
        lines.append("Connections: " + ", ".join(f"P{a}-P{b}" for a, b in edges))
    if heading_deg is not None:
        lines.append(f"Your current heading: {heading_deg:.0f} degrees (0 = +x, 90 = +y).")
    return "\n".join(lines)


def describe_action(answer: NavAnswer, travelled_m: float | None = None, outcome: str | None = None,
                    turned_deg: float | None = None, marker: tuple[int, float, float] | None = None) -> str:
    """A clean, action-centric history line for one step (what the agent chose, what happened).

    ``turned_deg`` is how far the body turned during the step (the robot's own odometry, left positive): the
    robot walks around doorways and ends facing its last leg, not always the point it was sent to."""
    if answer.stop:
        text = "Decided to stop."
    else:
        if answer.candidate is not None:  # a GTA-style map's candidate; ``marker``: where the views showed it
            text = f"Walked toward candidate C{answer.candidate}"
            if marker is not None:
                text += f", its marker at u={marker[1]:.2f}, v={marker[2]:.2f} in the {VIEW_NAMES[marker[0]]} view ({marker[0]})"
        else:
            text = f"Walked toward the point u={answer.u:.2f}, v={answer.v:.2f} in the {VIEW_NAMES[answer.view]} view ({answer.view})"
        if travelled_m is not None:
            text += f", travelled {travelled_m:.1f} m"
        if turned_deg is not None:
            text += f", turned {abs(turned_deg):.0f} degrees {'left' if turned_deg >= 0 else 'right'}"
        text += "."
    if outcome:
        text += f" {outcome.strip()}"
    return text


def build_nav_prompt(
    agent: AgentKind,
    instruction: str,
    history: Sequence[str],
    assistance: Assistance,
    views: Sequence[ViewInput],
    map_text: str | None = None,
    step: int | None = None,
    reasoning: str = "none",
) -> Prompt:
    """The navigation prompt for ``agent`` ("navgpt" or "mapgpt"); views are sorted 0/90/180/270;
    ``reasoning="cot"`` asks for step-by-step thoughts before the answer."""
    if agent not in ("navgpt", "mapgpt"):
        raise ValueError(f"agent must be 'navgpt' or 'mapgpt', got {agent!r}")
    if not instruction or not instruction.strip():
        raise ValueError("the instruction is empty")
    pviews = sorted((_as_view(v) for v in views), key=lambda v: v.heading)
    headings = [v.heading for v in pviews]
    if len(set(headings)) != len(headings) or any(h not in VIEW_HEADINGS for h in headings):
        raise ValueError(f"views must have distinct headings among {VIEW_HEADINGS}, got {headings}")
    if not pviews:
        raise ValueError("the prompt needs at least one view")

    blocks: list[TextBlock | ImageBlock] = [TextBlock(f"{INSTRUCTION_TITLE}\n{instruction.strip()}")]
    if agent == "mapgpt":
        blocks.append(TextBlock(map_text.strip() if map_text and map_text.strip() else f"{MAP_TITLE}\nNo places visited yet."))
    blocks.append(TextBlock(format_history(history)))
    block = format_assistance(assistance)
    if block:
        blocks.append(TextBlock(block))
    intro = VIEWS_TITLE if step is None else f"{VIEWS_TITLE} (step {step})"
    blocks.append(TextBlock(f"{intro}\nThe four views around you now, each followed by its image."))
    for v in pviews:
        blocks.append(TextBlock(f"{view_caption(v.heading)} {format_labels(v.labels)}"))
        blocks.append(ImageBlock(v.png, caption=f"[image: view {v.heading}, {VIEW_NAMES[v.heading]}]"))
    available = ", ".join(str(h) for h in headings)
    ask = COT_REQUEST if reasoning == "cot" else "Answer with one JSON object only, as described in the rules."
    blocks.append(TextBlock(
        f"{ANSWER_TITLE}\nChoose the next point to walk to (views available: {available}), or stop. {ask}"
    ))
    system = SYSTEM_RULES + (f"\n{COT_RULE}" if reasoning == "cot" else "")
    return Prompt(system=system, blocks=tuple(blocks))


def build_navgpt_prompt(instruction: str, history: Sequence[str], assistance: Assistance,
                        views: Sequence[ViewInput], step: int | None = None) -> Prompt:
    """NavGPT-style: instruction + action-centric history + [assistance] + the four views."""
    return build_nav_prompt("navgpt", instruction, history, assistance, views, step=step)


def build_mapgpt_prompt(instruction: str, history: Sequence[str], assistance: Assistance,
                        views: Sequence[ViewInput], map_text: str | None, step: int | None = None) -> Prompt:
    """MapGPT-style: NavGPT's prompt plus a text topological map of visited places."""
    return build_nav_prompt("mapgpt", instruction, history, assistance, views, map_text=map_text, step=step)
