"""API keys: read from environment variables only, and scrubbed from anything written to disk.

Keys never enter the configuration (``MllmConfig.api_key_env`` holds a variable *name*) or the
answer cache. :func:`redact` replaces every value of the known key variables in a string;
:func:`redact_obj` does the same through nested dicts/lists before JSON transcripts are written.
"""

from __future__ import annotations

import os
from typing import Any, Iterable, Mapping

COMMON_KEY_VARS: tuple[str, ...] = ("OPENAI_API_KEY", "GEMINI_API_KEY", "GOOGLE_API_KEY")
DEFAULT_KEY_VAR = {"openai": "OPENAI_API_KEY", "gemini": "GEMINI_API_KEY"}
# Also treat any variable with one of these suffixes as a secret (e.g. ANTHROPIC_API_KEY, HF_TOKEN).
_SECRET_SUFFIXES = ("_API_KEY", "_APIKEY", "_TOKEN", "_SECRET", "_SECRET_KEY")
# Values shorter than this are not redacted: replacing "1" or "yes" everywhere would mangle logs.
MIN_SECRET_LENGTH = 8


def key_var_names(extra: Iterable[str | None] = (), environ: Mapping[str, str] | None = None) -> list[str]:
    """Configured variable names, the common ones, and every ``*_API_KEY``/``*_TOKEN``-like name set."""
    env = os.environ if environ is None else environ
    names: list[str] = []
    for name in [*extra, *COMMON_KEY_VARS, *sorted(n for n in env if n.upper().endswith(_SECRET_SUFFIXES))]:
        if name and name not in names:
            names.append(name)
    return names


def secret_values(extra: Iterable[str | None] = (), environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """``{value: variable}`` for every key variable currently set to a long-enough value."""
    env = os.environ if environ is None else environ
    out: dict[str, str] = {}
    for name in key_var_names(extra, env):
        value = (env.get(name) or "").strip()
        if len(value) >= MIN_SECRET_LENGTH and value not in out:
            out[value] = name
    return out


def redact(text: str, extra: Iterable[str | None] = (), environ: Mapping[str, str] | None = None) -> str:
    """``text`` with every key value replaced by ``[REDACTED:<VARIABLE>]`` (longest values first)."""
    if not isinstance(text, str) or not text:
        return text
    for value, name in sorted(secret_values(extra, environ).items(), key=lambda kv: -len(kv[0])):
        if value in text:
            text = text.replace(value, f"[REDACTED:{name}]")
    return text


def redact_obj(obj: Any, extra: Iterable[str | None] = (), environ: Mapping[str, str] | None = None) -> Any:
    """A copy of a JSON-like structure with every string (keys included) redacted."""
    extra = tuple(extra)
    if isinstance(obj, str):
        return redact(obj, extra, environ)
    if isinstance(obj, Mapping):
        return {redact_obj(k, extra, environ): redact_obj(v, extra, environ) for k, v in obj.items()}
    if isinstance(obj, list):
        return [redact_obj(v, extra, environ) for v in obj]
    if isinstance(obj, tuple):
        return tuple(redact_obj(v, extra, environ) for v in obj)
    return obj


def read_key(var: str | None) -> str | None:
    """The key from environment variable ``var`` (``None`` when unset, empty or no variable named)."""
    if not var:
        return None
    value = os.environ.get(var, "").strip()
    return value or None
