"""Gemini natively through ``google-genai`` (``pip install 'talk2escape[gemini]'``).

The package is imported lazily, so everything else works without it. The key comes from an
environment variable (GEMINI_API_KEY by default, GOOGLE_API_KEY as a fallback). ``base_url``
overrides the endpoint (a proxy, or the loopback test server in ``tests/openai_server.py``).
"""

from __future__ import annotations

import time
from typing import Any

from talk2escape.navigation.mllm.keys import read_key
from talk2escape.navigation.mllm.prompt import MllmConfigError, MllmError, Prompt, TextBlock

DEFAULT_MODEL = "gemini-2.5-flash"
DEFAULT_KEY_VAR = "GEMINI_API_KEY"
FALLBACK_KEY_VAR = "GOOGLE_API_KEY"


def _genai():
    try:
        from google import genai
        from google.genai import types
    except ImportError as exc:
        raise MllmConfigError(
            "backend 'gemini' needs the google-genai package: pip install 'talk2escape[gemini]' "
            "(or pip install google-genai); alternatively use backend 'openai' with Gemini's "
            "OpenAI-compatible endpoint https://generativelanguage.googleapis.com/v1beta/openai/"
        ) from exc
    return genai, types


def build_contents(prompt: Prompt) -> list[Any]:
    """``google.genai.types.Content`` list for ``prompt``: one user turn, caption text before each image."""
    _, types = _genai()
    parts = []
    for block in prompt.blocks:
        if isinstance(block, TextBlock):
            parts.append(types.Part.from_text(text=block.text))
        else:
            if block.caption:
                parts.append(types.Part.from_text(text=block.caption))
            parts.append(types.Part.from_bytes(data=bytes(block.png), mime_type=block.mime_type))
    return [types.Content(role="user", parts=parts)]


class GeminiClient:
    name = "gemini"

    def __init__(
        self,
        model: str | None = None,
        *,
        api_key_env: str | None = DEFAULT_KEY_VAR,
        temperature: float = 0.0,
        timeout_s: float = 60.0,
        max_tokens: int | None = 2048,
        base_url: str | None = None,
    ) -> None:
        genai, types = _genai()
        self._types = types
        self.model = model or DEFAULT_MODEL
        self.temperature = float(temperature)
        self.timeout_s = float(timeout_s)
        self.max_tokens = max_tokens
        self.base_url = base_url
        self.last_latency_s: float | None = None
        tried = [v for v in (api_key_env, FALLBACK_KEY_VAR if api_key_env == DEFAULT_KEY_VAR else None) if v]
        key = next((k for k in (read_key(v) for v in tried) if k), None)
        if key is None:
            raise MllmConfigError(
                f"backend 'gemini' needs an API key: set the environment variable {' or '.join(tried) or DEFAULT_KEY_VAR}"
                " (or mllm.api_key_env to the variable that holds it)"
            )
        self.api_key_env = next(v for v in tried if read_key(v))
        http_options = types.HttpOptions(
            base_url=base_url or None,
            timeout=int(round(self.timeout_s * 1000)),  # milliseconds
            retry_options=types.HttpRetryOptions(attempts=1),  # ask_validated does the re-asking
        )
        self._client = genai.Client(api_key=key, http_options=http_options)

    def generation_config(self, prompt: Prompt) -> Any:
        kwargs: dict[str, Any] = {"temperature": self.temperature}
        if prompt.system:
            kwargs["system_instruction"] = prompt.system
        if self.max_tokens:
            kwargs["max_output_tokens"] = int(self.max_tokens)
        if prompt.expect_json:
            kwargs["response_mime_type"] = "application/json"
        return self._types.GenerateContentConfig(**kwargs)

    def complete(self, prompt: Prompt) -> str:
        self.last_latency_s = None
        t0 = time.monotonic()
        try:
            response = self._client.models.generate_content(
                model=self.model, contents=build_contents(prompt), config=self.generation_config(prompt)
            )
        finally:
            self.last_latency_s = time.monotonic() - t0
        text = getattr(response, "text", None)
        if not text:
            reason = None
            candidates = getattr(response, "candidates", None) or []
            if candidates:
                reason = getattr(candidates[0], "finish_reason", None)
            feedback = getattr(response, "prompt_feedback", None)
            raise MllmError(f"Gemini returned no text (finish reason: {reason}, prompt feedback: {feedback})")
        return text

    def __repr__(self) -> str:
        return f"GeminiClient(model={self.model!r}, key_env={self.api_key_env!r})"
