"""One cheap reachability check of the configured MLLM, before an episode (or a campaign) starts.

A dead ``mllm.base_url`` or a missing key otherwise shows up as an episode of fallbacks (the robot
holds at every step) that a campaign would count as a navigation failure. :func:`check_mllm` costs one
small HTTP request (``GET <base_url>/models``): any HTTP answer but 401/403 means the server is there
(some servers have no ``/models`` and answer 404, which is fine); a refused connection, a DNS failure
or a timeout means it is not. It never sends a prompt.
"""

from __future__ import annotations

from talk2escape.navigation.mllm.factory import key_var
from talk2escape.navigation.mllm.keys import read_key
from talk2escape.navigation.mllm.prompt import MllmConfigError

GEMINI_BASE_URL = "https://generativelanguage.googleapis.com/v1beta"
DEFAULT_CHECK_TIMEOUT_S = 5.0


class MllmUnreachableError(MllmConfigError):
    """The configured MLLM cannot answer: the message names the server and the key variable."""


def _base_url(cfg) -> str:
    if cfg.backend == "openai":
        from talk2escape.navigation.mllm.openai_client import DEFAULT_BASE_URL

        return (cfg.base_url or DEFAULT_BASE_URL).rstrip("/")
    return (cfg.base_url or GEMINI_BASE_URL).rstrip("/")


def check_mllm(cfg, timeout_s: float = DEFAULT_CHECK_TIMEOUT_S) -> str | None:
    """Raise :class:`MllmUnreachableError` if the MLLM of ``cfg`` (an ``MllmConfig``) cannot answer.

    Returns a one-line description of what was checked, or ``None`` for backends with no server
    (``offline``, ``replay``)."""
    if cfg.backend not in ("openai", "gemini"):
        return None
    import socket
    import urllib.error
    import urllib.request

    from talk2escape.navigation.mllm.openai_client import is_local_url

    url = _base_url(cfg)
    var = key_var(cfg)
    key = read_key(var)
    where = f"mllm.backend={cfg.backend}, server {url} (mllm.base_url), key variable {var or '(none)'}"
    if key is None and var and not (cfg.backend == "openai" and is_local_url(url)):
        raise MllmUnreachableError(f"{where}: the environment variable {var} is not set "
                                   "(set it, or mllm.api_key_env to the variable that holds the key)")
    headers = {}
    if key is not None:
        headers = {"Authorization": f"Bearer {key}"} if cfg.backend == "openai" else {"x-goog-api-key": key}
    timeout = min(timeout_s, cfg.timeout_s)
    try:
        with urllib.request.urlopen(urllib.request.Request(f"{url}/models", headers=headers), timeout=timeout) as r:
            status = r.status
    except urllib.error.HTTPError as exc:  # the server answered
        status = exc.code
    except (TimeoutError, socket.timeout):
        raise MllmUnreachableError(f"{where}: no answer within {timeout:.0f} s "
                                   "(is the server running? check mllm.base_url)") from None
    except (urllib.error.URLError, OSError, ValueError) as exc:
        reason = getattr(exc, "reason", exc)
        raise MllmUnreachableError(f"{where}: not reachable ({reason}); "
                                   "is the server running? check mllm.base_url") from None
    if status in (401, 403):
        raise MllmUnreachableError(f"{where}: the server refused the key (HTTP {status}); check the value of {var}")
    return f"{where}: reachable (HTTP {status})"
