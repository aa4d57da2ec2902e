"""The navigation answer: schema, answer-format instructions and a robust parser.

The model answers one JSON object::

    {"reasoning": "...", "view": 90, "u": 0.42, "v": 0.77}     # walk to that pixel of view 90
    {"reasoning": "...", "stop": true}                           # the goal is reached

``view`` is the heading of one of the four current views (0 front, 90 left, 180 back, 270 right,
counter-clockwise from the robot's heading); ``u`` runs left -> right and ``v`` top -> bottom, both
normalised to [0, 1] over that view's image.

:func:`parse_nav_answer` accepts the JSON inside code fences, after leading prose or before trailing
text. Anything wrong raises :class:`AnswerError` whose message names the field and the value, written
to be quoted back to the model when it is re-asked.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

VIEW_HEADINGS: tuple[int, ...] = (0, 90, 180, 270)
VIEW_NAMES: dict[int, str] = {0: "front", 90: "left", 180: "back", 270: "right"}
_NAME_TO_VIEW = {name: h for h, name in VIEW_NAMES.items()}


class AnswerError(ValueError):
    """The model's answer is unusable; ``str(exc)`` is the message quoted back to the model."""


class NavAnswer(BaseModel):
    """One navigation decision: ``stop``, or a target pixel ``(u, v)`` in view ``view``."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    reasoning: str
    stop: bool = False
    view: Literal[0, 90, 180, 270] | None = None
    u: float | None = None
    v: float | None = None
    candidate: int | None = None  # a GTA-style map's candidate waypoint, instead of a point in a view
    counterfactual: str | None = None  # the GTA-style prompt's "if I take candidate i" line

    @field_validator("candidate", mode="before")
    @classmethod
    def _candidate_id(cls, value: Any) -> Any:
        if value is None:
            return None
        if isinstance(value, str):
            text = value.strip().upper().lstrip("CP")
            if not text.isdigit():
                raise ValueError("must be a candidate number such as 3")
            return int(text)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value) or value < 0:
            raise ValueError("must be a candidate number such as 3")
        return int(value)

    @field_validator("counterfactual", mode="before")
    @classmethod
    def _counterfactual_text(cls, value: Any) -> Any:
        if value is None or isinstance(value, str):
            return value
        if isinstance(value, (list, dict)):
            return json.dumps(value)
        raise ValueError("must be a string")

    @field_validator("reasoning", mode="before")
    @classmethod
    def _reasoning_text(cls, value: Any) -> Any:
        if not isinstance(value, str):
            raise ValueError("must be a string")
        return value.strip()

    @field_validator("stop", mode="before")
    @classmethod
    def _stop_bool(cls, value: Any) -> Any:
        if value is None:
            return False
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in ("true", "false"):
            return value.strip().lower() == "true"
        raise ValueError("must be true or false")

    @field_validator("view", mode="before")
    @classmethod
    def _view_heading(cls, value: Any) -> Any:
        if value is None:
            return None
        if isinstance(value, bool):
            raise ValueError("must be one of 0, 90, 180, 270")
        if isinstance(value, str):
            text = value.strip().lower().rstrip("°").removesuffix("deg").strip()
            if text in _NAME_TO_VIEW:
                return _NAME_TO_VIEW[text]
            try:
                value = float(text)
            except ValueError:
                raise ValueError("must be one of 0, 90, 180, 270") from None
        if isinstance(value, float):
            if not value.is_integer():
                raise ValueError("must be one of 0, 90, 180, 270")
            value = int(value)
        if isinstance(value, int) and value in VIEW_HEADINGS:
            return value
        raise ValueError("must be one of 0, 90, 180, 270")

    @field_validator("u", "v", mode="before")
    @classmethod
    def _unit_interval(cls, value: Any) -> Any:
        if value is None:
            return None
        if isinstance(value, bool):
            raise ValueError("must be a number in [0, 1]")
        if isinstance(value, str):
            try:
                value = float(value.strip())
            except ValueError:
                raise ValueError("must be a number in [0, 1]") from None
        if not isinstance(value, (int, float)):
            raise ValueError("must be a number in [0, 1]")
        value = float(value)
        if not math.isfinite(value) or not 0.0 <= value <= 1.0:
            hint = " (normalised image coordinates, not pixels)" if math.isfinite(value) and value > 1.0 else ""
            raise ValueError(f"is outside [0, 1]{hint}")
        return value

    @model_validator(mode="after")
    def _target_or_stop(self) -> "NavAnswer":
        if self.stop or self.candidate is not None:
            return self
        missing = [name for name in ("view", "u", "v") if getattr(self, name) is None]
        if missing:
            raise ValueError(
                f"missing {', '.join(missing)}: give view, u and v, or \"stop\": true"
            )
        return self

    def summary(self) -> str:
        if self.stop:
            return "stop"
        if self.candidate is not None:
            return f"candidate C{self.candidate}"
        return f"view {self.view} ({VIEW_NAMES[self.view]}) at u={self.u:.2f}, v={self.v:.2f}"


# ---- answer-format instructions (the prompt quotes these; tests check they parse) -----------------
EXAMPLE_MOVE = '{"reasoning": "The doorway on my left leads to the kitchen the instruction mentions.", "view": 90, "u": 0.45, "v": 0.80}'
EXAMPLE_STOP = '{"reasoning": "The sofa the instruction ends at is right in front of me.", "stop": true}'

ANSWER_FORMAT = f"""Answer with ONE JSON object and nothing else, in one of these two forms:
{EXAMPLE_MOVE}
{EXAMPLE_STOP}
Fields:
- "reasoning": a string, one or two sentences on what you see and why you choose this target.
- "view": the heading of the view that contains your target, one of 0, 90, 180, 270 (integer).
- "u": horizontal position of the target in that view's image, from 0.0 (left edge) to 1.0 (right edge).
- "v": vertical position of the target in that view's image, from 0.0 (top edge) to 1.0 (bottom edge).
- "stop": true only when you have arrived where the instruction ends; then omit view, u and v.
Read u and v off the coordinate grid drawn on the image. Pick a point on the floor that you can walk to
(for a landmark: the floor right in front of it)."""


# ---- parsing --------------------------------------------------------------------------------------
_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_+-]*)[ \t]*\r?\n?(.*?)```", re.DOTALL)
_TRAILING_COMMA = re.compile(r",(\s*[}\]])")


def _clip(text: str, n: int = 80) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 3] + "..."


def extract_json_object(text: str) -> dict[str, Any]:
    """The first JSON object in ``text``: inside a code fence, or after/before other prose.

    Raises :class:`AnswerError` saying what is wrong when there is none.
    """
    if text is None or not str(text).strip():
        raise AnswerError("the answer was empty; expected one JSON object")
    text = str(text)
    candidates = [m.group(2) for m in _FENCE.finditer(text)]
    candidates.append(text)
    decoder = json.JSONDecoder()
    first_error: str | None = None
    for candidate in candidates:
        for source in (candidate, _TRAILING_COMMA.sub(r"\1", candidate)):
            for start in [i for i, ch in enumerate(source) if ch == "{"]:
                try:
                    obj, _ = decoder.raw_decode(source, start)
                except json.JSONDecodeError as exc:
                    if first_error is None:
                        first_error = f"{exc.msg} at character {exc.pos - start} of the object"
                    continue
                if isinstance(obj, dict):
                    return obj
    if first_error is not None:
        raise AnswerError(f"the answer is not valid JSON ({first_error}): {_clip(text)!r}")
    if text.strip().startswith("["):
        raise AnswerError("the answer is a JSON list; expected one JSON object {...}")
    raise AnswerError(f"no JSON object found in the answer: {_clip(text)!r}")


def describe_validation_error(exc: ValidationError) -> str:
    """One line per problem: field, value and what is wrong."""
    problems = []
    for err in exc.errors():
        where = ".".join(str(p) for p in err.get("loc", ()) if p != "__root__")
        msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
        if err.get("type") == "missing":
            problems.append(f'field "{where}" is missing')
        elif where:
            problems.append(f'field "{where}" = {json.dumps(err.get("input"), default=str)} {msg}'.rstrip())
        else:
            problems.append(msg)
    return "; ".join(problems)


M = TypeVar("M", bound=BaseModel)


def parse_model(text: str, model: type[M]) -> M:
    """Extract the JSON object from ``text`` and validate it against ``model``."""
    obj = extract_json_object(text)
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        raise AnswerError(describe_validation_error(exc)) from None


def parse_nav_answer(text: str) -> NavAnswer:
    """Parse a navigation answer; raises :class:`AnswerError` with a message for the model."""
    return parse_model(text, NavAnswer)
