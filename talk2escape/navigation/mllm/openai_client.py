"""Any OpenAI-compatible chat-completions server with image input, through the ``openai`` package.

Works with OpenAI itself, vLLM (``vllm serve ... --port 8000`` -> ``http://localhost:8000/v1``),
Ollama (``http://localhost:11434/v1``), llama.cpp's ``llama-server`` (``http://localhost:8080/v1``),
LM Studio (``http://localhost:1234/v1``) and Gemini's OpenAI-compatible endpoint
(``https://generativelanguage.googleapis.com/v1beta/openai/``, key in GEMINI_API_KEY).

Images travel as base64 ``data:image/png;base64,...`` URLs, each preceded by its caption as text.
The SDK's own retries are off: :func:`~talk2escape.navigation.mllm.ask.ask_validated` re-asks.
"""

from __future__ import annotations

import base64
import ipaddress
import time
from typing import Any
from urllib.parse import urlparse

from talk2escape.navigation.mllm.keys import read_key
from talk2escape.navigation.mllm.prompt import ImageBlock, MllmConfigError, MllmError, Prompt, TextBlock

DEFAULT_BASE_URL = "https://api.openai.com/v1"
DEFAULT_MODEL = "gpt-4o-mini"
DEFAULT_KEY_VAR = "OPENAI_API_KEY"
# Sent as the bearer token to servers that need none (the openai package insists on some value).
NO_KEY = "no-key"


def is_local_url(url: str) -> bool:
    """True for loopback, private-network and ``.local``/``localhost`` hosts (local model servers)."""
    host = (urlparse(url).hostname or "").lower()
    if host in ("localhost",) or host.endswith((".localhost", ".local")):
        return True
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return False
    return ip.is_loopback or ip.is_private or ip.is_link_local


def data_url(image: ImageBlock) -> str:
    return f"data:{image.mime_type};base64,{base64.b64encode(bytes(image.png)).decode('ascii')}"


def build_messages(prompt: Prompt) -> list[dict[str, Any]]:
    """Chat messages for ``prompt``: one system message, one user message with text and image parts."""
    parts: list[dict[str, Any]] = []
    for block in prompt.blocks:
        if isinstance(block, TextBlock):
            parts.append({"type": "text", "text": block.text})
        else:
            if block.caption:
                parts.append({"type": "text", "text": block.caption})
            parts.append({"type": "image_url", "image_url": {"url": data_url(block)}})
    messages: list[dict[str, Any]] = []
    if prompt.system:
        messages.append({"role": "system", "content": prompt.system})
    messages.append({"role": "user", "content": parts})
    return messages


class OpenAIChatClient:
    """A blocking chat-completions client; ``complete`` raises on timeouts, HTTP errors and outages."""

    name = "openai"

    def __init__(
        self,
        model: str | None = None,
        *,
        base_url: str | None = None,
        api_key_env: str | None = DEFAULT_KEY_VAR,
        temperature: float = 0.0,
        timeout_s: float = 60.0,
        max_tokens: int | None = 2048,
    ) -> None:
        try:
            import openai
        except ImportError as exc:  # pragma: no cover - a core dependency
            raise MllmConfigError("the 'openai' package is not installed: pip install openai") from exc
        self.model = model or DEFAULT_MODEL
        self.base_url = base_url or DEFAULT_BASE_URL
        self.api_key_env = api_key_env
        self.temperature = float(temperature)
        self.timeout_s = float(timeout_s)
        self.max_tokens = max_tokens
        self.last_latency_s: float | None = None
        key = read_key(api_key_env)
        if key is None:
            if api_key_env and not is_local_url(self.base_url):
                raise MllmConfigError(
                    f"the OpenAI-compatible server {self.base_url} needs an API key: set the environment "
                    f"variable {api_key_env} (or mllm.api_key_env to the variable holding it; "
                    "set it to an empty string for a server without authentication)"
                )
            key = NO_KEY
        # Pass the key explicitly: the SDK would otherwise fall back to OPENAI_API_KEY and could send
        # OpenAI's key to an unrelated server.
        self._client = openai.OpenAI(
            api_key=key, base_url=self.base_url, timeout=self.timeout_s, max_retries=0
        )

    def request_kwargs(self, prompt: Prompt) -> dict[str, Any]:
        kwargs: dict[str, Any] = {
            "model": self.model,
            "messages": build_messages(prompt),
            "temperature": self.temperature,
            "timeout": self.timeout_s,
        }
        if self.max_tokens:
            kwargs["max_tokens"] = int(self.max_tokens)
        return kwargs

    def complete(self, prompt: Prompt) -> str:
        self.last_latency_s = None
        t0 = time.monotonic()
        try:
            response = self._client.chat.completions.create(**self.request_kwargs(prompt))
        finally:
            self.last_latency_s = time.monotonic() - t0
        choices = getattr(response, "choices", None) or []
        if not choices:
            raise MllmError(f"{self.base_url}: the response has no choices")
        message = choices[0].message
        content = getattr(message, "content", None)
        if content is None:
            refusal = getattr(message, "refusal", None)
            raise MllmError(f"{self.base_url}: the response has no text content" + (f" (refusal: {refusal})" if refusal else ""))
        if isinstance(content, list):  # a few servers return content parts
            content = "".join(p.get("text", "") if isinstance(p, dict) else str(p) for p in content)
        return str(content)

    def close(self) -> None:
        self._client.close()

    def __repr__(self) -> str:
        return f"OpenAIChatClient(model={self.model!r}, base_url={self.base_url!r}, key_env={self.api_key_env!r})"
