"""Multimodal LLM layer: prompts, clients (OpenAI-compatible, Gemini), cache, replay, validated asks.

See docs/mllm.md. Network clients are imported lazily by :func:`make_client`.
"""

from talk2escape.navigation.mllm.ask import AskResult, Attempt, LatencyModel, ask_validated, reask_prompt
from talk2escape.navigation.mllm.cache import RUN_CACHE_FILE, AnswerCache, CachingClient, cache_key
from talk2escape.navigation.mllm.factory import key_var, make_backend, make_client
from talk2escape.navigation.mllm.keys import redact, redact_obj
from talk2escape.navigation.mllm.prompt import (
    ImageBlock,
    MllmClient,
    MllmConfigError,
    MllmError,
    Prompt,
    RecordedCallError,
    TextBlock,
    describe_exception,
    prompt_digest,
)
from talk2escape.navigation.mllm.replay import ReplayClient, ReplayMissError
from talk2escape.navigation.mllm.schema import (
    ANSWER_FORMAT,
    VIEW_HEADINGS,
    VIEW_NAMES,
    AnswerError,
    NavAnswer,
    parse_model,
    parse_nav_answer,
)

__all__ = [
    "ANSWER_FORMAT", "RUN_CACHE_FILE", "VIEW_HEADINGS", "VIEW_NAMES", "AnswerCache", "AnswerError", "AskResult",
    "Attempt", "CachingClient", "ImageBlock", "LatencyModel", "MllmClient", "MllmConfigError", "MllmError",
    "NavAnswer", "Prompt", "RecordedCallError", "ReplayClient", "ReplayMissError", "TextBlock", "ask_validated",
    "cache_key", "describe_exception", "key_var", "make_backend", "make_client", "parse_model", "parse_nav_answer", "prompt_digest",
    "reask_prompt", "redact", "redact_obj",
]
