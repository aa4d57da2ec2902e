"""Content-addressed SQLite cache of MLLM answers, and a journal of every call.

Key = sha256 over (backend, model, temperature, prompt) where the prompt part covers the system
text and every block in order: texts, image captions and image bytes (:func:`prompt_digest`).

One file holds two tables:

``answers``  one row per key: answer text, backend, model, temperature, the latency of the call that
             produced it, creation / last-hit timestamps and a hit count. Only successful calls.
``calls``    every ``complete`` in order (a *session* per client), its outcome (answer or error),
             source (api, cache, replay) and latency. A run folder's journal is what
             :class:`~talk2escape.navigation.mllm.replay.ReplayClient` re-plays, failures included.

Nothing here ever stores an API key; error texts are redacted before they are written.
"""

from __future__ import annotations

import hashlib
import sqlite3
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from talk2escape.navigation.mllm.keys import redact
from talk2escape.navigation.mllm.prompt import MllmClient, Prompt, describe_exception, prompt_digest

RUN_CACHE_FILE = "mllm_cache.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS answers (
    key TEXT PRIMARY KEY,
    prompt_digest TEXT NOT NULL,
    backend TEXT NOT NULL,
    model TEXT NOT NULL,
    temperature REAL NOT NULL,
    answer TEXT NOT NULL,
    latency_s REAL NOT NULL,
    created_at REAL NOT NULL,
    last_hit_at REAL,
    hits INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS answers_by_prompt ON answers (prompt_digest);
CREATE TABLE IF NOT EXISTS calls (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    session TEXT NOT NULL,
    key TEXT NOT NULL,
    prompt_digest TEXT NOT NULL,
    backend TEXT NOT NULL,
    model TEXT NOT NULL,
    temperature REAL NOT NULL,
    outcome TEXT NOT NULL CHECK (outcome IN ('answer', 'error')),
    source TEXT NOT NULL,
    answer TEXT,
    error TEXT,
    latency_s REAL NOT NULL,
    at REAL NOT NULL
);
"""


def cache_key(backend: str, model: str, temperature: float, prompt: Prompt) -> str:
    h = hashlib.sha256()
    for part in (backend, model, repr(float(temperature)), prompt_digest(prompt)):
        data = part.encode("utf-8")
        h.update(len(data).to_bytes(8, "big"))
        h.update(data)
    return h.hexdigest()


@dataclass(frozen=True)
class CachedAnswer:
    key: str
    prompt_digest: str
    backend: str
    model: str
    temperature: float
    answer: str
    latency_s: float
    created_at: float
    hits: int


@dataclass(frozen=True)
class CallRecord:
    seq: int
    session: str
    key: str
    prompt_digest: str
    backend: str
    model: str
    temperature: float
    outcome: str  # "answer" | "error"
    source: str  # "api" | "cache" | "replay"
    answer: str | None
    error: str | None
    latency_s: float
    at: float


class AnswerCache:
    """A thread-safe SQLite answer cache + call journal at ``path`` (created with its folder)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(str(self.path), check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA busy_timeout = 10000")
        with self._lock:
            self._db.executescript(_SCHEMA)

    @classmethod
    def open_existing(cls, path: str | Path) -> "AnswerCache":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no MLLM cache at {path}")
        return cls(path)

    # ---- answers ---------------------------------------------------------------------------------
    def get(self, key: str, *, count_hit: bool = True) -> CachedAnswer | None:
        with self._lock:
            row = self._db.execute(
                "SELECT key, prompt_digest, backend, model, temperature, answer, latency_s, created_at, hits "
                "FROM answers WHERE key = ?",
                (key,),
            ).fetchone()
            if row is None:
                return None
            if count_hit:
                self._db.execute(
                    "UPDATE answers SET hits = hits + 1, last_hit_at = ? WHERE key = ?", (time.time(), key)
                )
        return CachedAnswer(*row)

    def put(
        self, key: str, *, prompt_digest: str, backend: str, model: str, temperature: float, answer: str,
        latency_s: float,
    ) -> None:
        with self._lock:
            self._db.execute(
                "INSERT OR IGNORE INTO answers (key, prompt_digest, backend, model, temperature, answer, "
                "latency_s, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (key, prompt_digest, backend, model, float(temperature), answer, float(latency_s), time.time()),
            )

    def by_prompt(self, digest: str) -> list[CachedAnswer]:
        with self._lock:
            rows = self._db.execute(
                "SELECT key, prompt_digest, backend, model, temperature, answer, latency_s, created_at, hits "
                "FROM answers WHERE prompt_digest = ? ORDER BY created_at",
                (digest,),
            ).fetchall()
        return [CachedAnswer(*r) for r in rows]

    def __len__(self) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM answers").fetchone()[0])

    # ---- journal ---------------------------------------------------------------------------------
    def log_call(
        self, *, session: str, key: str, prompt_digest: str, backend: str, model: str, temperature: float,
        source: str, latency_s: float, answer: str | None = None, error: str | None = None,
    ) -> None:
        outcome = "error" if error is not None else "answer"
        with self._lock:
            self._db.execute(
                "INSERT INTO calls (session, key, prompt_digest, backend, model, temperature, outcome, source, "
                "answer, error, latency_s, at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (session, key, prompt_digest, backend, model, float(temperature), outcome, source, answer,
                 redact(error) if error is not None else None, float(latency_s), time.time()),
            )

    def calls(self, session: str | None = None) -> list[CallRecord]:
        query = "SELECT seq, session, key, prompt_digest, backend, model, temperature, outcome, source, answer, error, latency_s, at FROM calls"
        args: tuple = ()
        if session is not None:
            query += " WHERE session = ?"
            args = (session,)
        with self._lock:
            rows = self._db.execute(query + " ORDER BY seq", args).fetchall()
        return [CallRecord(*r) for r in rows]

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def __enter__(self) -> "AnswerCache":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class CachingClient:
    """Wraps a client: answers from ``cache`` when the key is known, else asks ``inner`` and stores.

    ``record`` (a run folder's cache, if different from ``cache``) receives a copy of every answer
    used and the call journal, so the run folder alone is enough to replay the run. Cache hits
    report the latency of the call that produced the answer (``last_latency_s``), so a warm cache
    does not make a measured-latency run faster in simulated time than a cold one.
    """

    def __init__(self, inner: MllmClient, cache: AnswerCache, *, record: AnswerCache | None = None,
                 session: str | None = None) -> None:
        self.inner = inner
        self.cache = cache
        self.record = record if record is not None and record.path.resolve() != cache.path.resolve() else None
        self.session = session or uuid.uuid4().hex
        self.temperature = float(getattr(inner, "temperature", 0.0) or 0.0)
        self.last_latency_s: float | None = None
        self.last_source: str | None = None
        self.api_calls = 0
        self.cache_hits = 0

    @property
    def name(self) -> str:
        return self.inner.name

    @property
    def model(self) -> str:
        return self.inner.model

    def key(self, prompt: Prompt) -> str:
        return cache_key(self.name, self.model, self.temperature, prompt)

    def _journal(self) -> AnswerCache:
        return self.record if self.record is not None else self.cache

    def complete(self, prompt: Prompt) -> str:
        key = self.key(prompt)
        digest = prompt_digest(prompt)
        meta = dict(prompt_digest=digest, backend=self.name, model=self.model, temperature=self.temperature)
        hit = self.cache.get(key)
        if hit is not None:
            self.cache_hits += 1
            self.last_latency_s, self.last_source = hit.latency_s, "cache"
            if self.record is not None:
                self.record.put(key, answer=hit.answer, latency_s=hit.latency_s, **meta)
            self._journal().log_call(session=self.session, key=key, source="cache", answer=hit.answer,
                                     latency_s=hit.latency_s, **meta)
            return hit.answer
        self.api_calls += 1
        self.last_source = "api"
        t0 = time.monotonic()
        try:
            answer = self.inner.complete(prompt)
        except Exception as exc:
            latency = getattr(self.inner, "last_latency_s", None)
            self.last_latency_s = latency if latency is not None else time.monotonic() - t0
            self._journal().log_call(session=self.session, key=key, source="api", error=describe_exception(exc),
                                     latency_s=self.last_latency_s, **meta)
            raise
        latency = getattr(self.inner, "last_latency_s", None)
        self.last_latency_s = latency if latency is not None else time.monotonic() - t0
        for store in (self.cache, self.record):
            if store is not None:
                store.put(key, answer=answer, latency_s=self.last_latency_s, **meta)
        self._journal().log_call(session=self.session, key=key, source="api", answer=answer,
                                 latency_s=self.last_latency_s, **meta)
        return answer

    def close(self) -> None:
        for store in (self.cache, self.record):
            if store is not None:
                store.close()
        closer = getattr(self.inner, "close", None)
        if callable(closer):
            closer()
