"""Ask, validate, re-ask, fall back: the one way the agent talks to a model.

:func:`ask_validated` never raises for model trouble. A malformed or out-of-range answer is re-asked
with the validation error quoted; a failed request (timeout, HTTP error, connection refused, empty
reply) is re-sent unchanged -- the model never saw it. Each counts as one attempt; after
``1 + max_reasks`` attempts the result is a *fallback* (``answer is None``): the agent holds position
and the run counts it. The only exceptions that propagate are those in ``propagate`` (by default a
replay miss, which means a replayed run diverged and must stop).
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass, field
from typing import Callable, Generic, TypeVar

from talk2escape.navigation.mllm.keys import redact
from talk2escape.navigation.mllm.prompt import MllmClient, Prompt, TextBlock, describe_exception
from talk2escape.navigation.mllm.replay import ReplayMissError

T = TypeVar("T")

REASK_TEMPLATE = "Your previous answer was invalid: {error}; answer again with JSON only."
_MAX_QUOTED = 600


class LatencyModel:
    """Simulated-time latency per call: measured, fixed or uniform(low, high) (seeded)."""

    def __init__(self, mode: str = "measured", fixed_s: float = 3.0, uniform_s: tuple[float, float] = (2.0, 8.0),
                 seed: int = 0) -> None:
        if mode not in ("measured", "fixed", "uniform"):
            raise ValueError(f"latency mode must be measured, fixed or uniform, got {mode!r}")
        self.mode, self.fixed_s, self.uniform_s = mode, float(fixed_s), (float(uniform_s[0]), float(uniform_s[1]))
        self._rng = random.Random(seed)

    @classmethod
    def from_config(cls, latency_cfg, seed: int = 0) -> "LatencyModel":
        return cls(latency_cfg.mode, latency_cfg.fixed_s, tuple(latency_cfg.uniform_s), seed)

    def charge(self, measured_s: float) -> float:
        if self.mode == "fixed":
            return self.fixed_s
        if self.mode == "uniform":
            return self._rng.uniform(*self.uniform_s)
        return max(0.0, float(measured_s))


@dataclass
class Attempt:
    """One call: the prompt sent, the raw answer (or None) and what was wrong with it (or None)."""

    prompt: Prompt
    raw: str | None
    error: str | None
    kind: str  # "ok" | "invalid" | "request_failed"
    latency_s: float
    charged_s: float
    source: str | None  # "api" | "cache" | "replay" | None (unknown)
    feedback: str | None = None  # the re-ask text appended to the original prompt, if any


@dataclass
class AskResult(Generic[T]):
    answer: T | None
    attempts: int
    errors: list[str] = field(default_factory=list)
    fallback: bool = False
    latency_s: float = 0.0  # sum over attempts: measured wall time, or recorded for cache hits / replay
    charged_s: float = 0.0  # sum over attempts after the latency model: what simulated time pays
    history: list[Attempt] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.answer is not None

    @property
    def reasks(self) -> int:
        return max(0, self.attempts - 1)

    @property
    def raw(self) -> str | None:
        """The raw text of the accepted answer (None on fallback)."""
        return self.history[-1].raw if self.answer is not None and self.history else None

    def to_record(self, image_ref=None) -> dict:
        """JSON-serialisable account for transcripts (images by reference, keys redacted)."""
        return {
            "ok": self.ok,
            "fallback": self.fallback,
            "attempts": self.attempts,
            "errors": list(self.errors),
            "latency_s": self.latency_s,
            "charged_s": self.charged_s,
            "calls": [
                {
                    "kind": a.kind,
                    "source": a.source,
                    "latency_s": a.latency_s,
                    "charged_s": a.charged_s,
                    "raw": redact(a.raw) if a.raw is not None else None,
                    "error": a.error,
                    "prompt_digest": a.prompt.to_record(image_ref)["digest"],
                    "feedback": a.feedback,
                }
                for a in self.history
            ],
        }


def reask_prompt(prompt: Prompt, raw: str, error: str, template: str = REASK_TEMPLATE) -> Prompt:
    """``prompt`` plus the rejected answer and the reason (``template`` says what to answer instead)."""
    quoted = raw if len(raw) <= _MAX_QUOTED else raw[:_MAX_QUOTED] + " ...(truncated)"
    return prompt.extended(
        TextBlock(f"Your previous answer was:\n{quoted}"),
        TextBlock(template.format(error=error)),
    )


def ask_validated(
    client: MllmClient,
    prompt: Prompt,
    parse: Callable[[str], T],
    max_reasks: int = 2,
    *,
    latency: LatencyModel | None = None,
    propagate: tuple[type[BaseException], ...] = (ReplayMissError,),
    clock: Callable[[], float] = time.monotonic,
    reask_template: str = REASK_TEMPLATE,
) -> AskResult[T]:
    """Ask ``client``; validate with ``parse`` (raises ``ValueError`` on a bad answer); re-ask.

    Returns an :class:`AskResult`; ``answer is None`` and ``fallback`` after ``1 + max_reasks``
    failed attempts. Never raises for model, validation or transport trouble.
    """
    latency = latency or LatencyModel("measured")
    result: AskResult[T] = AskResult(answer=None, attempts=0)
    current, feedback = prompt, None
    for _ in range(1 + max(0, int(max_reasks))):
        result.attempts += 1
        t0 = clock()
        raw: str | None = None
        try:
            raw = client.complete(current)
        except propagate:
            raise
        except Exception as exc:  # timeouts, HTTP errors, refused connections, empty replies
            error = f"the request failed ({describe_exception(exc)})"
            kind = "request_failed"
        else:
            try:
                answer = parse(raw)
            except Exception as exc:
                error, kind = redact(str(exc)) or type(exc).__name__, "invalid"
            else:
                error, kind = None, "ok"
        reported = getattr(client, "last_latency_s", None)
        measured = float(reported) if reported is not None else max(0.0, clock() - t0)
        charged = latency.charge(measured)
        result.latency_s += measured
        result.charged_s += charged
        result.history.append(Attempt(current, raw, error, kind, measured, charged, getattr(client, "last_source", None), feedback))
        if error is None:
            result.answer = answer
            return result
        result.errors.append(error)
        if kind == "invalid":
            current = reask_prompt(prompt, raw if raw is not None else "", error, reask_template)
            feedback = reask_template.format(error=error)
        # a failed request is re-sent unchanged
    result.fallback = True
    return result
