"""The dialogue history D_k and the "Navigation Assistance" block of the MLLM prompt.

Every exchange (the robot's question Q_k and the guide's hint F_k) is appended to a
:class:`DialogueHistory`; :func:`format_navigation_assistance` renders it as the text block that the
prompt builder places between the history and the current views. :func:`parse_hint` reads a hint
back into a structured :class:`Hint` for the offline (rule-based) agent -- the oracle's sentence as
well as a person's free text ("turn left", "go right about 90 degrees", "it's behind you").
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from typing import Iterator, Literal

Source = Literal["oracle", "human"]


@dataclass(frozen=True)
class Exchange:
    """One help-seeking exchange."""

    step: int  # reasoning step t at which the trigger fired
    trigger: str  # condition that fired: repeat | deviation | periodic | human
    reason: str  # the trigger's explanation
    question: str  # Q_k, from the translator
    hint: str | None  # F_k; None when nobody answered (human timeout / EOF)
    source: Source = "oracle"
    latency_s: float = 0.0  # wall time the answer took (charged in simulated time)
    time: float | None = None  # simulated time of the question, if the caller tracks it

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class DialogueHistory:
    exchanges: list[Exchange] = field(default_factory=list)

    def add(self, exchange: Exchange) -> Exchange:
        self.exchanges.append(exchange)
        return exchange

    def record(self, step: int, trigger: str, reason: str, question: str, hint: str | None,
               source: Source = "oracle", latency_s: float = 0.0, time: float | None = None) -> Exchange:
        return self.add(Exchange(step, trigger, reason, question, hint, source, latency_s, time))

    def __len__(self) -> int:
        return len(self.exchanges)

    def __iter__(self) -> Iterator[Exchange]:
        return iter(self.exchanges)

    def __bool__(self) -> bool:
        return bool(self.exchanges)

    @property
    def last(self) -> Exchange | None:
        return self.exchanges[-1] if self.exchanges else None

    def answered(self) -> list[Exchange]:
        return [e for e in self.exchanges if e.hint]

    def to_dicts(self) -> list[dict]:
        return [e.to_dict() for e in self.exchanges]

    def format_block(self, current_step: int | None = None, max_exchanges: int | None = 3) -> str:
        return format_navigation_assistance(self, current_step, max_exchanges)


BLOCK_TITLE = "Navigation Assistance"


def format_navigation_assistance(
    history: DialogueHistory | list[Exchange],
    current_step: int | None = None,
    max_exchanges: int | None = 3,
) -> str:
    """The "Navigation Assistance" block: the last ``max_exchanges`` exchanges, oldest first.

    Empty string when there is nothing to say (no exchanges), so the prompt builder can skip the
    block. Each exchange says at which step it happened, why the robot asked, the question and the
    guide's answer; hints are relative to the robot's heading *when it asked*, and the block says so
    when ``current_step`` shows that steps have passed since.
    """
    exchanges = list(history)
    if not exchanges:
        return ""
    shown = exchanges[-max_exchanges:] if max_exchanges else exchanges
    lines = [f"## {BLOCK_TITLE}",
             "You asked a guide for help. The guide knows where the goal is; trust the most recent "
             "answer over your own guesses."]
    if len(shown) < len(exchanges):
        lines.append(f"({len(exchanges) - len(shown)} earlier exchange(s) omitted.)")
    for i, e in enumerate(shown):
        latest = i == len(shown) - 1
        head = f"- Step {e.step}"
        if e.trigger:
            head += f" ({e.trigger}: {e.reason})" if e.reason else f" ({e.trigger})"
        if latest:
            head += " [most recent]"
        lines.append(head + ":")
        lines.append(f'  You asked: "{e.question}"')
        who = "Guide" if e.source == "oracle" else "Human guide"
        if e.hint:
            lines.append(f'  {who}: "{e.hint}"')
        else:
            lines.append(f"  {who}: (no answer)")
    last = shown[-1]
    if current_step is not None and current_step > last.step and last.hint:
        lines.append(
            f"Note: the most recent answer was given at step {last.step}, {current_step - last.step} step(s) ago, "
            "relative to your heading at that time."
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# parsing hints
# ---------------------------------------------------------------------------------------------
Direction = Literal["left", "right", "back", "ahead"]


@dataclass(frozen=True)
class Hint:
    """A hint in structured form.

    ``very_close`` hints carry no direction. Otherwise ``direction`` is left/right/back/ahead,
    ``angle_deg`` the unsigned turn if one was stated (None otherwise) and ``distance_m`` the stated
    distance (None otherwise). ``along_m``: how far the goal is along the way, where the hint says so
    apart from the distance to walk (a guide who tells the way: "go about 3 m ... 9 m along the way"; then
    ``distance_m`` is the stretch to walk, not the goal's distance). :attr:`turn_deg` is the signed turn
    (CCW/left positive) an agent should make, defaulting to 90 degrees for a bare "left"/"right".
    """

    very_close: bool = False
    direction: Direction | None = None
    angle_deg: float | None = None
    distance_m: float | None = None
    along_m: float | None = None

    @property
    def turn_deg(self) -> float | None:
        if self.very_close or self.direction is None:
            return None
        if self.direction == "ahead":
            return 0.0
        if self.direction == "back":
            return 180.0
        a = 90.0 if self.angle_deg is None else self.angle_deg
        return a if self.direction == "left" else -a


_NUMBER_WORDS = {
    "zero": 0, "five": 5, "ten": 10, "fifteen": 15, "twenty": 20, "thirty": 30, "forty": 40,
    "forty five": 45, "forty-five": 45, "sixty": 60, "seventy": 70, "eighty": 80, "ninety": 90,
    "a hundred": 100, "one hundred": 100, "hundred": 100, "one eighty": 180,
    "a hundred and eighty": 180, "one hundred and eighty": 180, "one hundred eighty": 180,
    "one": 1, "two": 2, "three": 3, "four": 4, "six": 6, "seven": 7, "eight": 8, "nine": 9,
    "a couple of": 2, "a few": 3, "half a": 0.5,
}
_NUM_WORD_RE = "|".join(sorted((re.escape(k) for k in _NUMBER_WORDS), key=len, reverse=True))
_NUM = rf"(?<![\w.])(\d+(?:\.\d+)?|{_NUM_WORD_RE})"

_ANGLE_RE = re.compile(rf"{_NUM}\s*(?:°|º|deg\b|degs\b|degrees?\b)", re.I)
_DIST_RE = re.compile(rf"{_NUM}\s*(?:m\b|meters?\b|metres?\b|metre\b)", re.I)
_METRES = r"\s*(?:m\b|meters?\b|metres?\b|metre\b)"
_ALONG_RE = re.compile(rf"along the way\W*{_NUM}{_METRES}|{_NUM}{_METRES}\s+along the way", re.I)
_CLOCK_RE = re.compile(r"\b(1[0-2]|[1-9])\s*o'?\s*clock\b", re.I)
_VERY_CLOSE_RE = re.compile(
    r"\b(very close|quite close|right there|almost there|you(?:'re| are) (?:there|close)|"
    r"(?:you(?:'ve| have)? )?arrived|(?:the )?goal is here|you made it|stop here|just stop)\b",
    re.I,
)
_NEG_RE = re.compile(r"\b(?:not|don'?t|do not|no|never|avoid|instead of)\b(?:\s+\w+){0,2}\s*$", re.I)
_DIR_WORDS = [
    (re.compile(r"\b(?:behind (?:you|me)|turn(?:ing)? (?:a)?round|u-?turn|go(?:ing)? back|back(?:wards?)?|"
                r"(?:the )?other way|opposite direction|reverse)\b", re.I), "back"),
    (re.compile(r"\b(?:left)\b", re.I), "left"),
    (re.compile(r"\b(?:right)\b(?!\s+(?:there|now|away|here))", re.I), "right"),
    (re.compile(r"\b(?:straight(?: ahead| on)?|ahead|forwards?|keep going)\b", re.I), "ahead"),
]


def _num(token: str) -> float:
    t = token.strip().lower()
    try:
        return float(t)
    except ValueError:
        return float(_NUMBER_WORDS[t])


def parse_hint(text: str | None) -> Hint | None:
    """Read a hint (oracle sentence or free human text) into a :class:`Hint`; None if nothing usable.

    Rules: "very close"-type phrases win. Otherwise the direction is the last direction phrase that is
    not negated ("not left, go right" -> right); "behind you"/"turn around" is back (180 deg);
    "N o'clock" is converted (3 -> right 90, 9 -> left 90, 6 -> back); a side said together with
    "behind"/"back" and no angle is 135 deg to that side; the angle is the first number
    followed by a degree unit and the distance the first number followed by m/metres. A bare
    "90 degrees" without a side is not enough (returns None), except 180 which means back.
    """
    if not text or not text.strip():
        return None
    s = " ".join(text.split())
    along_match = _ALONG_RE.search(s)
    along = _num(along_match.group(1) or along_match.group(2)) if along_match else None
    # the distance to walk: the first one said that is not the goal's distance along the way
    m = next((d for d in _DIST_RE.finditer(s)
              if along_match is None or not along_match.start() <= d.start() < along_match.end()), None)
    distance = _num(m.group(1)) if m else None
    if _VERY_CLOSE_RE.search(s):
        return Hint(very_close=True, distance_m=distance)
    m = _ANGLE_RE.search(s)
    angle = _num(m.group(1)) if m else None

    found: list[tuple[int, str]] = []
    for rx, name in _DIR_WORDS:
        for mm in rx.finditer(s):
            if _NEG_RE.search(s[: mm.start()]):
                continue
            found.append((mm.start(), name))
    clock = _CLOCK_RE.search(s)
    if clock:
        h = int(clock.group(1)) % 12
        theta = (12 - h) * 30 % 360  # 12 -> 0, 9 -> 90 (left), 3 -> 270 (= right 90)
        if theta == 0:
            found.append((clock.start(), "ahead"))
        elif theta == 180:
            found.append((clock.start(), "back"))
        elif theta < 180:
            found.append((clock.start(), "left"))
            angle = angle if angle is not None else float(theta)
        else:
            found.append((clock.start(), "right"))
            angle = angle if angle is not None else float(360 - theta)
    if not found:
        if angle is not None and abs(angle - 180.0) < 1e-9:
            return Hint(direction="back", angle_deg=180.0, distance_m=distance, along_m=along)
        return None
    # a side (left/right) beats a generic "ahead" or "back" said in the same breath, e.g.
    # "go back and then turn left" -> the turn that matters is the side; a lone back/ahead stands.
    found.sort()
    sides = [d for _, d in found if d in ("left", "right")]
    direction: Direction = sides[-1] if sides else found[-1][1]  # type: ignore[assignment]
    if direction == "back":
        angle = 180.0
    elif angle is None and any(d == "back" for _, d in found):
        angle = 135.0  # "behind you, on the left": back-left
    elif direction == "ahead":
        angle = 0.0 if angle is None else angle
    return Hint(direction=direction, angle_deg=angle, distance_m=distance, along_m=along)
