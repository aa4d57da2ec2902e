"""``--mllm replay``: answer only from a recorded run, never calling a model.

:class:`ReplayClient` re-plays the call journal of a run folder's ``mllm_cache.sqlite`` (or any cache
file): each prompt is matched, by its content digest, to the earliest not-yet-replayed recorded call
with the same prompt, and gets that call's outcome -- the answer, or the recorded failure (raised
as :class:`RecordedCallError`, so a timeout in the recorded run is a timeout again) -- and its
recorded latency. Prompts the journal lacks are answered from the ``answers`` table when it holds
exactly one answer for them. Anything else raises :class:`ReplayMissError`: the replay diverged from
the recording, and that must stop the run loudly rather than become a silent fallback.
"""

from __future__ import annotations

import uuid
from collections import defaultdict, deque
from pathlib import Path

from talk2escape.navigation.mllm.cache import RUN_CACHE_FILE, AnswerCache, CallRecord
from talk2escape.navigation.mllm.prompt import MllmError, Prompt, RecordedCallError, prompt_digest


class ReplayMissError(MllmError):
    """The replayed run asked something the recording never answered."""


def resolve_cache_path(path: str | Path) -> Path:
    """A run folder -> its ``mllm_cache.sqlite``; a file path is returned unchanged."""
    path = Path(path)
    return path / RUN_CACHE_FILE if path.is_dir() else path


class ReplayClient:
    name = "replay"

    def __init__(self, source: AnswerCache, *, record: AnswerCache | None = None, session: str | None = None,
                 in_sequence: bool = False):
        """``in_sequence``: serve the recorded calls in their order whatever the prompt (``mllm.replay_order:
        sequence``), not by the prompt's digest."""
        self.source = source
        self.in_sequence = in_sequence
        self.record = record
        self.session = session or uuid.uuid4().hex
        self.last_latency_s: float | None = None
        self.last_source: str | None = None
        self.served = 0
        self.api_calls = 0  # always: replay never calls a model
        recorded = source.calls()
        self._sequence: deque[CallRecord] = deque(recorded)
        self._pending: dict[str, deque[CallRecord]] = defaultdict(deque)
        for call in recorded:
            self._pending[call.prompt_digest].append(call)
        self.recorded_calls = len(recorded)
        first = recorded[0] if recorded else None
        self.recorded_backend = first.backend if first else "unknown"
        self.model = first.model if first else "unknown"

    @classmethod
    def from_path(cls, path: str | Path, *, record: AnswerCache | None = None,
                  in_sequence: bool = False) -> "ReplayClient":
        cache_path = resolve_cache_path(path)
        if not cache_path.is_file():
            raise MllmError(
                f"replay: no recorded MLLM cache at {cache_path} (expected a run folder containing "
                f"{RUN_CACHE_FILE}, or the path of a cache file)"
            )
        return cls(AnswerCache(cache_path), record=record, in_sequence=in_sequence)

    def complete(self, prompt: Prompt) -> str:
        digest = prompt_digest(prompt)
        if self.in_sequence:
            return self._next_in_sequence(digest)
        queue = self._pending.get(digest)
        if queue:
            call = queue.popleft()
            self._serve(call.key, digest, call.backend, call.model, call.temperature, call.latency_s,
                        call.answer, call.error)
            if call.outcome == "error":
                raise RecordedCallError(call.error or "recorded failure")
            return call.answer or ""
        answers = {a.answer: a for a in self.source.by_prompt(digest)}
        if len(answers) == 1:
            a = next(iter(answers.values()))
            self._serve(a.key, digest, a.backend, a.model, a.temperature, a.latency_s, a.answer, None)
            return a.answer
        why = (
            f"{len(answers)} different recorded answers for it" if answers
            else "no recorded answer for it"
        )
        raise ReplayMissError(
            f"replay miss: prompt {digest[:16]} (replayed call {self.served + 1}, "
            f"{self.recorded_calls} recorded in {self.source.path}) has {why}; "
            "the replayed run diverged from the recording"
        )

    def _next_in_sequence(self, digest: str) -> str:
        if not self._sequence:
            raise ReplayMissError(
                f"replay in sequence: call {self.served + 1} asked, {self.recorded_calls} recorded in "
                f"{self.source.path}; the replayed run asks more than the recording answered")
        call = self._sequence.popleft()
        self._serve(call.key, digest, call.backend, call.model, call.temperature, call.latency_s, call.answer,
                    call.error)
        if call.outcome == "error":
            raise RecordedCallError(call.error or "recorded failure")
        return call.answer or ""

    def _serve(self, key, digest, backend, model, temperature, latency_s, answer, error) -> None:
        self.served += 1
        self.last_latency_s = float(latency_s)
        self.last_source = "replay"
        if self.record is not None:
            if answer is not None and error is None:
                self.record.put(key, prompt_digest=digest, backend=backend, model=model,
                                temperature=temperature, answer=answer, latency_s=latency_s)
            self.record.log_call(session=self.session, key=key, prompt_digest=digest, backend=backend,
                                 model=model, temperature=temperature, source="replay", latency_s=latency_s,
                                 answer=answer if error is None else None, error=error)

    @property
    def unreplayed(self) -> int:
        """Recorded calls not replayed (yet); 0 at the end of a faithful replay."""
        if self.in_sequence:
            return len(self._sequence)
        return sum(len(q) for q in self._pending.values())

    def close(self) -> None:
        self.source.close()
        if self.record is not None:
            self.record.close()
