"""Vision-language translator: the four current views + why we stopped -> one short grounded question.

Two variants:

* **Offline template** (:func:`offline_question`): for each view (front, left, back, right) the most
  prominent landmark in its segmentation -- ignoring background, floor, wall, ceiling, robot and
  unknown, and requiring at least ``min_fraction`` (0.5 %) of the image -- plus the failure mode named
  from the trigger: "I seem to be going in circles. I am facing a sofa, with a door on my left and a
  plant behind me; which direction should I take?". It only ever names labels visible now.
* **MLLM** (:func:`mllm_question`): :func:`translator_prompt` builds the instruction text (visible
  landmarks and relative directions only, name the likely failure mode, one short question); the
  caller's ``complete(text_prompt, images) -> str`` runs the model; :func:`check_question` rejects an
  answer that mentions a scene label not visible in the current views (or is empty, too long or not a
  question), in which case the template is used.

Views are any objects with ``heading_deg`` (0/90/180/270 = front/left/back/right, CCW),
``segmentation`` (H, W int label ids) and ``frame.labels`` (id -> name, 0 = background); ``depth``
and ``rgb`` are used when present.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

IGNORED_LABELS = frozenset({"background", "floor", "wall", "ceiling", "robot", "unknown"})
SLOTS = {0: "front", 90: "left", 180: "back", 270: "right"}
_WHERE = {"left": "on my left", "right": "on my right", "back": "behind me"}

FAILURE_SENTENCES = {
    "repeat": "I seem to be going in circles.",
    "deviation": "I think I am moving away from where I should go.",
}
FAILURE_MODES = {
    "repeat": "looping: the robot keeps coming back to the same spot",
    "deviation": "drifting away from the goal, most likely a wrong branch at an ambiguous intersection "
    "or a dead end",
    "periodic": "none detected (a scheduled check-in); describe the scene and ask for the direction",
    "human": "a human supervisor judged that the robot needs help",
}

Complete = Callable[[str, list], str]


# ---------------------------------------------------------------------------------------------
# reading the views
# ---------------------------------------------------------------------------------------------
def _labels_of(view: Any) -> tuple[str, ...]:
    frame = getattr(view, "frame", None)
    labels = getattr(frame, "labels", None) if frame is not None else None
    if labels is None:
        labels = getattr(view, "labels", None)
    if labels is None:
        raise TypeError("a view needs frame.labels (id -> label name)")
    return tuple(labels)


def _segmentation_of(view: Any) -> np.ndarray:
    seg = getattr(view, "segmentation", None)
    if seg is None:
        seg = getattr(getattr(view, "frame", None), "segmentation", None)
    if seg is None:
        raise TypeError("a view needs a segmentation image")
    return np.asarray(seg)


def slot_of(view: Any) -> str:
    """front / left / back / right from the view's nominal heading (nearest multiple of 90 deg)."""
    h = int(round(float(view.heading_deg) / 90.0)) % 4 * 90
    return SLOTS[h]


def humanize(label: str) -> str:
    """``coffee_table`` -> ``coffee table``."""
    return " ".join(re.split(r"[_\-]+", label)).strip()


def _article(noun: str) -> str:
    return "an" if noun[:1].lower() in "aeiou" else "a"


def view_landmarks(view: Any, min_fraction: float = 0.005,
                   ignore: Iterable[str] = IGNORED_LABELS) -> list[tuple[str, int]]:
    """(label, pixel count) of the landmarks in one view, most prominent first.

    A landmark is a label not in ``ignore`` covering at least ``min_fraction`` of the image (and at
    least one pixel). Ties are broken by name so the result is deterministic.
    """
    seg = _segmentation_of(view)
    labels = _labels_of(view)
    ignore = set(ignore)
    if seg.size == 0:
        return []
    ids, counts = np.unique(seg.astype(np.int64, copy=False), return_counts=True)
    threshold = max(1.0, min_fraction * seg.size)
    found: dict[str, int] = {}
    for i, c in zip(ids.tolist(), counts.tolist()):
        if i <= 0 or i >= len(labels) or c < threshold:
            continue
        name = labels[i]
        if name in ignore:
            continue
        found[name] = found.get(name, 0) + int(c)  # two ids with one name: add up
    return sorted(found.items(), key=lambda kv: (-kv[1], kv[0]))


def _ordered(views: Sequence[Any]) -> list[Any]:
    order = {"front": 0, "left": 1, "back": 2, "right": 3}
    return sorted(views, key=lambda v: order[slot_of(v)])


def landmarks_by_slot(views: Sequence[Any], min_fraction: float = 0.005) -> dict[str, list[str]]:
    """front/left/back/right -> landmark names (most prominent first) for the given views."""
    out: dict[str, list[str]] = {}
    for v in _ordered(views):
        out.setdefault(slot_of(v), []).extend(n for n, _ in view_landmarks(v, min_fraction))
    return out


def visible_labels(views: Sequence[Any], min_fraction: float = 0.0) -> set[str]:
    """Landmark labels visible in any of the views (by default: any pixel at all)."""
    return {n for v in views for n, _ in view_landmarks(v, min_fraction)}


def scene_vocabulary(views: Sequence[Any]) -> set[str]:
    """Every landmark label the scene knows (visible or not), from the views' label tables."""
    return {n for v in views for n in _labels_of(v)[1:] if n not in IGNORED_LABELS}


def front_blocked(views: Sequence[Any], near: float = 0.8) -> bool:
    """True when the centre of the front view's depth image is mostly closer than ``near`` (m)."""
    for v in views:
        if slot_of(v) != "front":
            continue
        depth = getattr(v, "depth", None)
        if depth is None:
            return False
        d = np.asarray(depth, dtype=float)
        if d.ndim != 2 or d.size == 0:
            return False
        h, w = d.shape
        centre = d[h // 3 : 2 * h // 3 + 1, w // 3 : 2 * w // 3 + 1]
        valid = centre[centre > 0]
        return valid.size > 0.5 * centre.size and float(np.median(valid)) < near
    return False


# ---------------------------------------------------------------------------------------------
# offline template
# ---------------------------------------------------------------------------------------------
def _join(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def describe_scene(views: Sequence[Any], min_fraction: float = 0.005) -> str:
    """"I am facing a sofa, with a door on my left and a plant behind me" (no final punctuation)."""
    slots = landmarks_by_slot(views, min_fraction)
    prominent = {s: humanize(names[0]) for s, names in slots.items() if names}
    return scene_sentence(prominent, front_blocked(views))


def scene_sentence(prominent: dict[str, str], blocked: bool) -> str:
    """The scene part of the template from the most prominent landmark per slot (front/left/right/back,
    names as spoken) and whether the way ahead is blocked."""
    others = [f"{_article(humanize(prominent[s]))} {humanize(prominent[s])} {_WHERE[s]}"
              for s in ("left", "right", "back") if s in prominent]
    if "front" in prominent:
        noun = humanize(prominent["front"])
        head = f"I am {'stuck ' if blocked else ''}facing {_article(noun)} {noun}"
        return head + (f", with {_join(others)}" if others else "")
    if others:
        return ("The way ahead is blocked, and I see " if blocked else "I see ") + _join(others)
    return "The way ahead is blocked and I see no clear landmarks" if blocked else "I see no clear landmarks around me"


def failure_sentence(trigger_kind: str) -> str:
    """The failure mode named from the trigger; '' (neutral) for periodic, human and anything else."""
    return FAILURE_SENTENCES.get(trigger_kind, "")


def offline_question(views: Sequence[Any], trigger_kind: str = "periodic", min_fraction: float = 0.005) -> str:
    """The template question; names only labels that are prominent in the current views."""
    return template_question(describe_scene(views, min_fraction), trigger_kind)


def template_question(scene: str, trigger_kind: str) -> str:
    q = f"{scene}; which direction should I take?"
    lead = failure_sentence(trigger_kind)
    return f"{lead} {q}" if lead else q


# ---------------------------------------------------------------------------------------------
# MLLM translator
# ---------------------------------------------------------------------------------------------
TRANSLATOR_SYSTEM = (
    "You are the voice of a four-legged robot that follows a spoken navigation instruction. It has just "
    "stopped to ask a human guide for help. You see its four current camera views: front, left, back and "
    "right, relative to the robot's body.\n"
    "Write ONE short question (at most 30 words) for the guide that:\n"
    "- refers only to landmarks you can see in these views, and only with relative directions "
    "(in front, on my left, on my right, behind me);\n"
    "- names the most plausible failure: looping, a dead end, or an ambiguous intersection;\n"
    "- never speculates about rooms, objects or places that are not visible;\n"
    "- asks which direction to take.\n"
    "Answer with the question only, no preamble."
)


def translator_prompt(views: Sequence[Any], trigger_kind: str, reason: str = "",
                      min_fraction: float = 0.005) -> str:
    """The translator's full text prompt (system rules + this situation); images go alongside."""
    return TRANSLATOR_SYSTEM + "\n\n" + translator_situation(views, trigger_kind, reason, min_fraction)


def translator_situation(views: Sequence[Any], trigger_kind: str, reason: str = "",
                         min_fraction: float = 0.005) -> str:
    """This situation, for the translator: why the robot stopped, the failure mode, the landmarks per view."""
    slots = landmarks_by_slot(views, min_fraction)
    lines = ["Situation:"]
    why = f"{trigger_kind} trigger" + (f": {reason}" if reason else "")
    lines.append(f"- Why the robot stopped: {why}.")
    lines.append(f"- Likely failure mode: {FAILURE_MODES.get(trigger_kind, 'unknown')}.")
    if front_blocked(views):
        lines.append(BLOCKED_LINE)
    lines.append("- Images, in order: " + ", ".join(slot_of(v) for v in _ordered(views)) + ".")
    lines.append(LANDMARKS_LINE)
    for s in ("front", "left", "back", "right"):
        if s in slots:
            names = ", ".join(humanize(n) for n in slots[s]) or "none"
            lines.append(f"  {s}: {names}")
    return "\n".join(lines)


BLOCKED_LINE = "- The way ahead is blocked at close range (possible dead end)."
LANDMARKS_LINE = "- Landmarks recognised in each view (you may mention only these):"
_WHY_RE = re.compile(r"^- Why the robot stopped: (\w+) trigger", re.M)
_SLOT_LINE_RE = re.compile(r"^  (front|left|back|right): (.*)$", re.M)


def template_from_situation(text: str) -> str:
    """The template question from the translator's situation text alone (what the offline stand-in
    reads when it plays the translator): the same sentence :func:`offline_question` builds from the views."""
    m = _WHY_RE.search(text)
    kind = m.group(1) if m else "periodic"
    prominent = {}
    for slot, names in _SLOT_LINE_RE.findall(text.split(LANDMARKS_LINE, 1)[-1]):
        first = names.split(", ")[0].strip()
        if first and first != "none":
            prominent[slot] = first
    return template_question(scene_sentence(prominent, BLOCKED_LINE in text), kind)



class OfflineStandIn:
    """The offline MLLM stand-in of a whole run: a translator prompt gets the template question from the
    situation text it carries (what an MLLM playing the translator reads); every other prompt goes to the
    navigation stand-in, whose attributes this forwards."""

    def __init__(self, navigator: Any):
        self.navigator = navigator

    def complete(self, prompt: Any) -> str:
        if prompt.system == TRANSLATOR_SYSTEM:
            return template_from_situation("\n".join(getattr(b, "text", "") for b in prompt.blocks))
        return self.navigator.complete(prompt)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.navigator, name)


def _mention_re(label: str) -> re.Pattern:
    words = [re.escape(w) for w in re.split(r"[_\-\s]+", label) if w]
    body = r"[\s_\-]+".join(words)
    return re.compile(rf"\b{body}(?:s|es)?\b", re.I)


def mentioned_labels(text: str, vocabulary: Iterable[str]) -> set[str]:
    """The labels of ``vocabulary`` that ``text`` mentions (plural forms count; longer labels first,
    so 'coffee table' is not also read as 'table')."""
    rest = text
    out: set[str] = set()
    for label in sorted(set(vocabulary), key=lambda s: (-len(s), s)):
        rx = _mention_re(label)
        if rx.search(rest):
            out.add(label)
            rest = rx.sub(" ", rest)
    return out


def clean_question(text: str) -> str:
    """First non-empty line, without surrounding quotes or a 'Question:' prefix."""
    lines = [ln.strip() for ln in (text or "").strip().splitlines() if ln.strip()]
    q = lines[0] if lines else ""
    q = re.sub(r"^(?:question|q)\s*:\s*", "", q, flags=re.I)
    return q.strip().strip('"“”\'').strip()


def check_question(question: str, views: Sequence[Any], extra_vocabulary: Iterable[str] = (),
                   max_words: int = 60) -> str | None:
    """Why ``question`` is unacceptable, or None when it is fine.

    It must be non-empty, at most ``max_words`` words, contain a '?', and mention no label of the
    scene's vocabulary (the views' label tables plus ``extra_vocabulary``) that is not visible (any
    pixel) in the current views.
    """
    if not question:
        return "empty question"
    if len(question.split()) > max_words:
        return f"too long ({len(question.split())} words)"
    if "?" not in question:
        return "not a question"
    allowed = visible_labels(views, 0.0)
    vocabulary = scene_vocabulary(views) | set(extra_vocabulary)
    mentioned = mentioned_labels(question, vocabulary | allowed)
    bad = sorted(mentioned - allowed)
    if bad:
        return "mentions labels not visible in the current views: " + ", ".join(bad)
    return None


REASK_QUESTION = "Your previous answer was not usable: {error}; answer again with the question only."


def parse_question(raw: str, views: Sequence[Any], extra_vocabulary: Iterable[str] = ()) -> str:
    """The model's answer as a question, or ValueError saying what is wrong with it (for re-asking)."""
    q = clean_question(raw if isinstance(raw, str) else "")
    problem = check_question(q, views, extra_vocabulary)
    if problem:
        raise ValueError(problem)
    return q


@dataclass(frozen=True)
class TranslatorResult:
    question: str
    source: str  # "template" or "mllm"
    rejected: str | None = None  # why the MLLM's answer was not used, if it was not
    raw: str | None = None  # the MLLM's raw answer
    prompt: str | None = None


def mllm_question(views: Sequence[Any], trigger_kind: str, reason: str, complete: Complete,
                  images: list | None = None, min_fraction: float = 0.005,
                  extra_vocabulary: Iterable[str] = ()) -> TranslatorResult:
    """Ask the MLLM for the question; fall back to the template when its answer fails the post-check
    (or the call raises). ``images`` defaults to the views' ``rgb`` arrays in front/left/back/right order."""
    prompt = translator_prompt(views, trigger_kind, reason, min_fraction)
    if images is None:
        images = [v.rgb for v in _ordered(views) if getattr(v, "rgb", None) is not None]
    fallback = offline_question(views, trigger_kind, min_fraction)
    try:
        raw = complete(prompt, images)
    except Exception as exc:  # noqa: BLE001 - any client failure falls back to the template
        return TranslatorResult(fallback, "template", f"MLLM call failed: {type(exc).__name__}: {exc}", None, prompt)
    try:
        q = parse_question(raw, views, extra_vocabulary)
    except ValueError as problem:
        return TranslatorResult(fallback, "template", str(problem), raw, prompt)
    return TranslatorResult(q, "mllm", None, raw, prompt)


class OfflineTranslator:
    name = "offline"

    def __init__(self, min_fraction: float = 0.005):
        self.min_fraction = min_fraction

    def ask(self, views: Sequence[Any], trigger_kind: str, reason: str = "") -> TranslatorResult:
        return TranslatorResult(offline_question(views, trigger_kind, self.min_fraction), "template")


class MllmTranslator:
    name = "mllm"

    def __init__(self, complete: Complete, min_fraction: float = 0.005):
        self.complete = complete
        self.min_fraction = min_fraction

    def ask(self, views: Sequence[Any], trigger_kind: str, reason: str = "",
            images: list | None = None) -> TranslatorResult:
        return mllm_question(views, trigger_kind, reason, self.complete, images, self.min_fraction)


def make_translator(cfg: Any = None, complete: Complete | None = None):
    """The configured translator (``DialogueConfig.translator``); ``mllm`` needs ``complete``.

    A run does not come through here for ``mllm``: the loop asks its own MLLM client
    (:meth:`talk2escape.mission.loop.Talk2EscapeLoop.translate`), with its cache, replay, re-asks and latency."""
    if cfg is None:
        from talk2escape.config import DialogueConfig

        cfg = DialogueConfig()
    cfg = getattr(cfg, "dialogue", cfg)
    if cfg.translator == "mllm":
        if complete is None:
            raise ValueError("the mllm translator needs a complete(text_prompt, images) callable")
        return MllmTranslator(complete, cfg.min_label_fraction)
    return OfflineTranslator(cfg.min_label_fraction)
