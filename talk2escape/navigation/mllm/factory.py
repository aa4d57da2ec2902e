"""Build the configured client: backend + answer cache + run-folder journal (or a replay)."""

from __future__ import annotations

from pathlib import Path

from talk2escape.navigation.mllm.cache import RUN_CACHE_FILE, AnswerCache, CachingClient
from talk2escape.navigation.mllm.keys import DEFAULT_KEY_VAR
from talk2escape.navigation.mllm.prompt import MllmClient, MllmConfigError
from talk2escape.navigation.mllm.replay import ReplayClient


def key_var(cfg) -> str | None:
    """The environment variable holding the key for ``cfg`` (the backend's default when unset)."""
    return cfg.api_key_env if cfg.api_key_env is not None else DEFAULT_KEY_VAR.get(cfg.backend)


def make_backend(cfg) -> MllmClient:
    """The bare network client for backends ``openai`` and ``gemini`` (no cache)."""
    if cfg.backend == "openai":
        from talk2escape.navigation.mllm.openai_client import OpenAIChatClient

        return OpenAIChatClient(cfg.model, base_url=cfg.base_url, api_key_env=key_var(cfg),
                                temperature=cfg.temperature, timeout_s=cfg.timeout_s, max_tokens=cfg.max_tokens)
    if cfg.backend == "gemini":
        from talk2escape.navigation.mllm.gemini_client import GeminiClient

        return GeminiClient(cfg.model, api_key_env=key_var(cfg), temperature=cfg.temperature,
                            timeout_s=cfg.timeout_s, max_tokens=cfg.max_tokens, base_url=cfg.base_url)
    raise MllmConfigError(f"backend {cfg.backend!r} has no network client")


def make_client(cfg, run_dir: str | Path | None = None, *, offline: MllmClient | None = None) -> MllmClient:
    """The client a run uses, from an ``MllmConfig``.

    - ``offline``: the deterministic stand-in passed as ``offline`` (the navigation layer owns it).
    - ``openai`` / ``gemini``: the network client.
    - ``replay``: answers from ``cfg.replay_from`` (a run folder or cache file) only.

    Every backend but ``replay`` is wrapped in a :class:`CachingClient` over ``cfg.cache`` (or the run
    folder's ``mllm_cache.sqlite`` when unset); with a run folder, the folder's cache always gets a
    copy of the answers used plus the call journal, so ``--mllm replay`` can re-run it from the
    folder alone. Without a run folder and without ``cfg.cache`` the client is not cached.
    """
    run_cache = AnswerCache(Path(run_dir) / RUN_CACHE_FILE) if run_dir is not None else None
    if cfg.backend == "replay":
        if not cfg.replay_from:
            raise MllmConfigError("backend 'replay' needs mllm.replay_from: the run folder to replay")
        return ReplayClient.from_path(cfg.replay_from, record=run_cache, in_sequence=cfg.replay_order == "sequence")
    if cfg.backend == "offline":
        if offline is None:
            raise MllmConfigError("backend 'offline' needs the offline agent's client (make_client(..., offline=...))")
        inner = offline
    else:
        inner = make_backend(cfg)
    if cfg.cache:
        return CachingClient(inner, AnswerCache(Path(cfg.cache).expanduser()), record=run_cache)
    if run_cache is not None:
        return CachingClient(inner, run_cache)
    return inner
