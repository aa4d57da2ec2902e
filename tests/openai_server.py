"""A real HTTP server on loopback that speaks the OpenAI chat-completions API (and Gemini's
``generateContent``), answering from a script, and recording every request it gets.

Usage::

    with ScriptedServer([Reply.text('{"reasoning": "...", "stop": true}'), Reply.error(500)]) as srv:
        client = OpenAIChatClient("test-model", base_url=srv.url, api_key_env=None, timeout_s=1.0)
        ...
        srv.requests[0].body["messages"]

Replies are consumed in order, one per request; when the script runs out, ``default`` answers (or,
when no default is given, HTTP 500 "script exhausted"). ``responder`` (a callable from the parsed
request to a :class:`Reply`) replaces the script entirely, for tests that answer from the prompt.
"""

from __future__ import annotations

import base64
import json
import threading
import time
from collections import deque
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Callable, Iterable


@dataclass(frozen=True)
class Reply:
    kind: str  # "text" | "error" | "raw"
    content: str = ""
    status: int = 200
    delay_s: float = 0.0

    @classmethod
    def text(cls, content: str, delay_s: float = 0.0) -> "Reply":
        """A proper chat completion whose ``choices[0].message.content`` is ``content``."""
        return cls("text", content, 200, delay_s)

    @classmethod
    def json(cls, obj: Any, delay_s: float = 0.0) -> "Reply":
        return cls.text(json.dumps(obj), delay_s)

    @classmethod
    def error(cls, status: int = 500, message: str = "internal server error", delay_s: float = 0.0) -> "Reply":
        return cls("error", message, status, delay_s)

    @classmethod
    def timeout(cls, delay_s: float = 5.0, then: str = '{"reasoning": "too late", "stop": true}') -> "Reply":
        """Sleep past the client's timeout, then (too late) answer."""
        return cls("text", then, 200, delay_s)

    @classmethod
    def raw(cls, body: str, status: int = 200) -> "Reply":
        """A body sent verbatim (e.g. not JSON at all)."""
        return cls("raw", body, status)


@dataclass
class RecordedRequest:
    method: str
    path: str
    headers: dict[str, str]
    body: Any  # parsed JSON (or the raw text when it is not JSON)
    received_at: float

    # ---- OpenAI chat-completions helpers ---------------------------------------------------------
    @property
    def messages(self) -> list[dict]:
        return self.body.get("messages", []) if isinstance(self.body, dict) else []

    def user_parts(self) -> list[dict]:
        parts: list[dict] = []
        for m in self.messages:
            if m.get("role") == "user":
                c = m.get("content")
                parts.extend(c if isinstance(c, list) else [{"type": "text", "text": c}])
        return parts

    def texts(self) -> list[str]:
        return [p["text"] for p in self.user_parts() if p.get("type") == "text"]

    def image_urls(self) -> list[str]:
        return [p["image_url"]["url"] for p in self.user_parts() if p.get("type") == "image_url"]

    def images(self) -> list[bytes]:
        """Decoded bytes of every ``data:`` image URL, in order."""
        out = []
        for url in self.image_urls():
            head, _, data = url.partition(",")
            if not head.startswith("data:") or not head.endswith(";base64"):
                raise ValueError(f"not a base64 data URL: {url[:40]}")
            out.append(base64.b64decode(data))
        return out

    def system(self) -> str | None:
        for m in self.messages:
            if m.get("role") == "system":
                return m.get("content")
        return None

    def full_text(self) -> str:
        return "\n".join(self.texts())


class ScriptedServer:
    def __init__(self, script: Iterable[Reply] = (), default: Reply | None = None,
                 responder: Callable[[RecordedRequest], Reply] | None = None, host: str = "127.0.0.1") -> None:
        self._script: deque[Reply] = deque(script)
        self.default = default
        self.responder = responder
        self.requests: list[RecordedRequest] = []
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args) -> None:  # keep test output clean
                pass

            def do_GET(self) -> None:
                if self.path.rstrip("/").endswith("/models"):
                    self._send(200, {"object": "list", "data": [{"id": "scripted", "object": "model"}]})
                else:
                    self._send(404, {"error": {"message": f"no route {self.path}"}})

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                raw = self.rfile.read(length).decode("utf-8", "replace")
                try:
                    body = json.loads(raw)
                except json.JSONDecodeError:
                    body = raw
                req = RecordedRequest("POST", self.path, {k.lower(): v for k, v in self.headers.items()}, body,
                                      time.time())
                gemini = ":generateContent" in self.path
                if not gemini and not self.path.rstrip("/").endswith("/chat/completions"):
                    self._send(404, {"error": {"message": f"no route {self.path}"}})
                    return
                reply = server._next(req)
                if reply.delay_s and server._stopping.wait(reply.delay_s):
                    return
                try:
                    if reply.kind == "raw":
                        self._send_bytes(reply.status, reply.content.encode(), "text/plain")
                    elif reply.kind == "error":
                        self._send(reply.status, {"error": {"message": reply.content, "type": "server_error",
                                                            "code": reply.status}})
                    elif gemini:
                        self._send(200, _gemini_body(reply.content, req))
                    else:
                        self._send(200, _chat_body(reply.content, req))
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client gave up (timeout): exactly what a timeout test wants

            def _send(self, status: int, obj: Any) -> None:
                self._send_bytes(status, json.dumps(obj).encode(), "application/json")

            def _send_bytes(self, status: int, data: bytes, ctype: str) -> None:
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)
                self.wfile.flush()

        self._httpd = ThreadingHTTPServer((host, 0), Handler)
        self._httpd.daemon_threads = True
        self._thread: threading.Thread | None = None

    # ---- script ------------------------------------------------------------------------------
    def _next(self, req: RecordedRequest) -> Reply:
        with self._lock:
            self.requests.append(req)
            if self.responder is not None:
                return self.responder(req)
            if self._script:
                return self._script.popleft()
        return self.default or Reply.error(500, "script exhausted")

    def push(self, *replies: Reply) -> None:
        with self._lock:
            self._script.extend(replies)

    @property
    def remaining(self) -> int:
        return len(self._script)

    # ---- addresses ---------------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self._httpd.server_address[1]

    @property
    def root(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def url(self) -> str:
        """The OpenAI-style base URL (``.../v1``)."""
        return f"{self.root}/v1"

    @property
    def chat_requests(self) -> list[RecordedRequest]:
        return [r for r in self.requests if r.path.rstrip("/").endswith("/chat/completions")]

    # ---- lifecycle ---------------------------------------------------------------------------
    def start(self) -> "ScriptedServer":
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05},
                                        daemon=True, name="scripted-openai-server")
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stopping.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def __enter__(self) -> "ScriptedServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def _chat_body(content: str, req: RecordedRequest) -> dict:
    model = req.body.get("model", "scripted") if isinstance(req.body, dict) else "scripted"
    return {
        "id": f"chatcmpl-scripted-{len(content)}",
        "object": "chat.completion",
        "created": int(time.time()),
        "model": model,
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2},
    }


def _gemini_body(content: str, req: RecordedRequest) -> dict:
    return {
        "candidates": [{"content": {"role": "model", "parts": [{"text": content}]}, "finishReason": "STOP",
                        "index": 0}],
        "usageMetadata": {"promptTokenCount": 1, "candidatesTokenCount": 1, "totalTokenCount": 2},
        "modelVersion": req.path.split("/models/")[-1].split(":")[0],
    }
