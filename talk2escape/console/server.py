"""The web console: a supervisor watches a run, answers the robot, halts it, looks back over its steps.

One small ASGI app (FastAPI, served by uvicorn in a background thread of the run process, so the
simulation loop never waits for a page) with one static page (``assets/console/console.html``):

* ``GET /``                the page; ``GET /api/state`` the whole current state as JSON
* ``GET /api/steps``       every recorded step, read from the run folder's transcript.jsonl (the
                           temporal buffer); ``GET /api/steps/N`` one step with its prompt text
* ``GET /files/...``       the run folder's views/, sheets/ and map.png (nothing else of the folder)
* ``WS /ws``               the live feed: every change is broadcast to every open page; pages send
                           ``answer`` (first one wins), ``halt``, ``estop`` (deploy only), ``latency``

:class:`ConsoleHub` holds the state and the connections; :class:`LiveConsole` is the loop's
:class:`~talk2escape.mission.loop.LoopObserver` that feeds it; :class:`ConsoleServer` runs it all.
``t2e console RUN_DIR`` serves the same page read-only over a finished run folder.

Security: loopback by default without a token; any other address needs the token, checked
on every HTTP and WebSocket request: ``?token=`` (first page load: it becomes an HttpOnly cookie holding
a value derived from the token, and the browser is sent on without the token in its address),
the cookie, or ``Authorization: Bearer``. The token and API keys never reach a page or the run folder.
WebSocket origins must match the host (a page elsewhere cannot drive a loopback console).
"""

from __future__ import annotations

import asyncio
import base64
import hashlib
import hmac
import ipaddress
import json
import math
import secrets
import threading
import time
from importlib import resources
from pathlib import Path
from typing import Any, Callable
from urllib.parse import urlencode, urlsplit

import numpy as np
from fastapi import WebSocket  # at module level: FastAPI resolves the (postponed) annotations from here

from talk2escape.dialogue.supervisor import AnswerRejected, SupervisorDesk
from talk2escape.mission.loop import LoopObserver

COOKIE = "t2e_console"
MAX_MESSAGE_CHARS = 20_000  # a page's WebSocket message (an answer and the steps it looked at)
TRACK_POINTS = 400  # at most this many points of the estimated track per broadcast
SERVED_PREFIXES = ("views/", "sheets/")  # the parts of the run folder a page may fetch
SERVED_FILES = ("map.png",)


def now_ms() -> float:
    return time.time() * 1e3


def is_loopback(host: str) -> bool:
    if host in ("localhost", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def page_html() -> str:
    return resources.files("talk2escape").joinpath("assets/console/console.html").read_text(encoding="utf-8")


def _finite(x: Any) -> Any:
    """JSON has no inf/nan: they become None (an obstacle 'at infinity' is no obstacle)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return _finite(x.item())
    return x


def _data_url(path: Path) -> str | None:
    try:
        return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")
    except OSError:
        return None  # the page falls back to fetching the file


def _thin(track: list, n: int = TRACK_POINTS) -> list[list[float]]:
    """(x, y) of at most ``n`` points of a (t, x, y, yaw) track, the last one always kept."""
    if not track:
        return []
    idx = np.unique(np.linspace(0, len(track) - 1, min(n, len(track))).astype(int))
    return [[round(float(track[i][1]), 3), round(float(track[i][2]), 3)] for i in idx]


# ---- access ------------------------------------------------------------------------------------------
class ConsoleAuth:
    """The token rule. ``token`` None: open (loopback only). The cookie holds an HMAC of the token, never
    the token itself, so what reaches the browser cannot be typed into ``?token=`` elsewhere."""

    def __init__(self, host: str, token: str | None = None):
        if token is not None and not token.strip():
            raise ValueError("--console-token: empty token")
        if token is None and not is_loopback(host):
            token = secrets.token_urlsafe(24)
            self.generated = True
        else:
            self.generated = False
        self.token = token
        self.host = host
        self.session = (hmac.new(token.encode(), b"t2e-console-session", hashlib.sha256).hexdigest()
                        if token else None)

    @property
    def required(self) -> bool:
        return self.token is not None

    def _same(self, given: str | None, expected: str | None) -> bool:
        return bool(given) and expected is not None and hmac.compare_digest(given.encode(), expected.encode())

    def query_ok(self, query_token: str | None) -> bool:
        return self._same(query_token, self.token)

    def host_ok(self, host_header: str | None) -> bool:
        """Without a token the console answers only to loopback names: a page elsewhere whose name was
        rebound to 127.0.0.1 (DNS rebinding) is not let in."""
        if self.required:
            return True
        name = urlsplit("//" + (host_header or "")).hostname or ""
        return is_loopback(name)

    def allowed(self, query_token: str | None, cookie: str | None, authorization: str | None) -> bool:
        if not self.required:
            return True
        bearer = None
        if authorization and authorization.lower().startswith("bearer "):
            bearer = authorization[7:].strip()
        return self.query_ok(query_token) or self._same(cookie, self.session) or self._same(bearer, self.token)


# ---- the state every page sees ---------------------------------------------------------------------
class ConsoleHub:
    """The console's state and its open pages. ``publish`` may be called from any thread; it updates the
    state and queues the message for every page on the server's event loop."""

    def __init__(self, mode: str, run_dir: Path, instruction: str = "", title: str = "",
                 estop_available: bool = False):
        self.run_dir = Path(run_dir)
        self.state: dict[str, Any] = {
            "mode": mode,  # live | replay
            "instruction": instruction, "title": title, "estop_available": estop_available,
            "step": None, "phase": "starting", "views": None, "live": None, "track": [], "waypoints": [],
            "triggers": [], "dialogue": [], "question": None, "halts": [], "finished": None, "steps_recorded": 0,
        }
        self._lock = threading.Lock()
        self._clients: dict[int, asyncio.Queue] = {}
        self._ids = 0
        self.loop: asyncio.AbstractEventLoop | None = None
        self.latencies: list[dict] = []  # what pages measured: server publish -> received / rendered
        self.on_estop: Callable[[str], None] | None = None  # deploy: damp the motors (the watchdog's path)

    def snapshot(self) -> dict:
        with self._lock:
            return json.loads(json.dumps(self.state))

    def publish(self, kind: str, payload: dict, update: dict | None = None) -> None:
        msg = {"type": kind, "t_pub": now_ms(), **_finite(payload)}
        with self._lock:
            if update:
                self.state.update(_finite(update))
            text = json.dumps(msg)
            queues = list(self._clients.values())
        loop = self.loop
        if loop is None or loop.is_closed():
            return
        for q in queues:
            try:
                loop.call_soon_threadsafe(q.put_nowait, text)
            except RuntimeError:  # the server's loop has stopped
                pass

    def connect(self) -> tuple[int, asyncio.Queue]:
        q: asyncio.Queue = asyncio.Queue()
        with self._lock:
            self._ids += 1
            self._clients[self._ids] = q
            return self._ids, q

    def disconnect(self, cid: int) -> None:
        with self._lock:
            self._clients.pop(cid, None)

    @property
    def pages(self) -> int:
        with self._lock:
            return len(self._clients)


def read_transcript(run_dir: Path) -> list[dict]:
    """The run folder's transcript records (the complete lines; a line being written is skipped)."""
    path = Path(run_dir) / "transcript.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return out


def step_summary(rec: dict) -> dict:
    """One step as the scrubber lists it: views, poses, trigger, exchange, answer, outcome."""
    views = [f"views/step_{rec['step']:03d}_view_{h:03d}.png" for h in (0, 90, 180, 270)]
    wp = rec.get("waypoint") or {}
    return _finite({
        "step": rec["step"], "time": rec.get("time"), "pose_est": rec.get("pose_est_world"),
        "trigger": rec.get("trigger"), "exchange": rec.get("exchange"), "answer": rec.get("answer"),
        "waypoint": wp.get("world_xy"), "status": wp.get("status"), "views": views,
    })


def prompt_text(rec: dict) -> str:
    """The prompt's text blocks in order, images named by their files (what the model read)."""
    parts = []
    for block in (rec.get("prompt") or {}).get("blocks", []):
        if block.get("type") == "text":
            parts.append(block.get("text", ""))
        elif block.get("type") == "image":
            parts.append(f"[image {block.get('ref', '')}]")
    return "\n\n".join(parts)


def dialogue_from(records: list[dict]) -> list[dict]:
    out = []
    for rec in records:
        ex = rec.get("exchange")
        if ex:
            console = ex.get("console") or {}
            out.append({"step": rec["step"], "question": ex.get("question"), "hint": ex.get("hint"),
                        "source": ex.get("source"), "latency_s": ex.get("latency_s"),
                        "viewed_steps": console.get("viewed_steps", [])})
    return out


# ---- the loop's observer -----------------------------------------------------------------------------
class LiveConsole(LoopObserver):
    """Feeds a :class:`ConsoleHub` from the loop, and tells the desk which step and phase the loop is in
    (so a Halt is logged with where it was pressed)."""

    def __init__(self, hub: ConsoleHub, desk: SupervisorDesk | None, state_period_s: float = 0.2):
        self.hub = hub
        self.desk = desk
        self.state_period_s = state_period_s
        self._next_state = 0.0
        if desk is not None:
            desk.on_event = self._desk_event

    def _phase(self, step: int, phase: str) -> None:
        if self.desk is not None:
            self.desk.set_phase(step, phase)
        self.hub.publish("phase", {"step": step, "phase": phase}, {"step": step, "phase": phase})

    def step_started(self, loop, step: int) -> None:
        self._phase(step, "looking")

    def views_captured(self, loop, step: int, views) -> None:
        from talk2escape.perception.prompt_views import visible_labels

        names = {0: "front", 90: "left", 180: "back", 270: "right"}
        out = []
        for v in views:
            labels = visible_labels(v.segmentation, v.frame.labels,
                                    min_fraction=loop.cfg.dialogue.min_label_fraction)
            out.append({"heading": int(v.heading_deg), "name": names.get(int(v.heading_deg), ""),
                        "src": f"views/step_{step:03d}_view_{int(v.heading_deg):03d}.png",
                        "labels": [lab.name for lab in labels[:8]]})
        views_state = {"step": step, "views": out}
        # the images ride in the message itself (the PNGs the recorder has just written): one message, no
        # four requests that would each wait for the simulation thread to let go of the GIL
        inline = [{**v, "data": _data_url(self.hub.run_dir / v["src"])} for v in out]
        self.hub.publish("views", {"step": step, "views": inline}, {"views": views_state})
        self._state(loop, force=True)

    def monitor_checked(self, loop, step: int, decision) -> None:
        d = {"step": step, "fire": decision.fire, "kind": decision.kind, "reason": decision.reason}
        self.hub.publish("monitor", d, {"monitor_decision": d})
        self._state(loop, force=True)  # the interventions count and the monitor's quantities, before any question
        self._phase(step, "walking")

    def step_recorded(self, loop, record: dict) -> None:
        s = step_summary(record)
        with self.hub._lock:
            n = self.hub.state["steps_recorded"] + 1
        update = {"steps_recorded": n, "waypoints": [list(w) for w in loop.waypoints],
                  "triggers": [list(t) for t in loop.trigger_points]}
        if record.get("exchange"):
            update["dialogue"] = dialogue_from(read_transcript(self.hub.run_dir))
        self.hub.publish("step", {"summary": s, "steps_recorded": n, **update}, update)

    def sampled(self, loop, t: float) -> None:
        self._state(loop)

    def _state(self, loop, force: bool = False) -> None:
        wall = time.monotonic()
        if not force and wall < self._next_state:
            return
        self._next_state = wall + self.state_period_s
        live = loop.live_state()
        track = _thin(loop.est_track)
        self.hub.publish("state", {"live": live, "track": track}, {"live": live, "track": track})

    def finished(self, metrics: dict) -> None:
        keep = ("steps", "stop_called", "exit_reason", "sr", "ne", "spl", "count", "fell", "sim_time_s", "time_s")
        done = {k: metrics[k] for k in keep if k in metrics}
        self.hub.publish("finished", {"finished": done}, {"finished": done, "phase": "finished", "question": None})

    def _desk_event(self, kind: str, payload: dict) -> None:
        if kind == "question":
            self.hub.publish("question", {"question": payload}, {"question": payload})
            self.hub.publish("phase", {"step": payload["step"], "phase": "asking"}, {"phase": "asking"})
        elif kind == "answered":
            self.hub.publish("answered", payload, {"question": None})
            self.hub.publish("phase", {"step": self.desk.step, "phase": "walking"}, {"phase": "walking"})
        elif kind == "halt":
            with self.hub._lock:
                halts = self.hub.state["halts"] + [payload]
            self.hub.publish("halt", payload, {"halts": halts})
        elif kind == "poll":
            self.hub.publish("poll", payload)


def replay_hub(run_dir: Path) -> ConsoleHub:
    """The read-only console's state from a finished run folder."""
    run_dir = Path(run_dir)
    if not (run_dir / "transcript.jsonl").exists():
        raise FileNotFoundError(f"{run_dir}: not a run folder (no transcript.jsonl)")
    records = read_transcript(run_dir)
    metrics = {}
    if (run_dir / "metrics.json").exists():
        metrics = json.loads((run_dir / "metrics.json").read_text())
    track, waypoints, triggers = [], [], []
    if (run_dir / "trajectory.npz").exists():
        with np.load(run_dir / "trajectory.npz") as z:
            est = z["estimate"] if "estimate" in z else np.zeros((0, 4))
            track = _thin(est.tolist())
            waypoints = np.asarray(z["waypoints"]).reshape(-1, 2).tolist() if "waypoints" in z else []
            triggers = np.asarray(z["triggers"]).reshape(-1, 2).tolist() if "triggers" in z else []
    instruction = ""
    if records:
        blocks = (records[0].get("prompt") or {}).get("blocks", [])
        text = next((b.get("text", "") for b in blocks if b.get("type") == "text"), "")
        instruction = text.split("\n", 1)[1] if text.startswith("## Instruction\n") else text
    hub = ConsoleHub("replay", run_dir, instruction=instruction, title=run_dir.name)
    if records:  # the last capture stands as the "current" step
        last = step_summary(records[-1])
        names = ("front", "left", "back", "right")
        hub.state["views"] = {"step": last["step"], "views": [
            {"heading": h, "name": n, "src": src, "labels": []}
            for h, n, src in zip((0, 90, 180, 270), names, last["views"])]}
    keep = ("steps", "stop_called", "exit_reason", "sr", "ne", "spl", "count", "fell", "sim_time_s", "time_s")
    hub.state.update(_finite({
        "track": track, "waypoints": waypoints, "triggers": triggers, "dialogue": dialogue_from(records),
        "steps_recorded": len(records), "phase": "finished",
        "finished": {k: metrics[k] for k in keep if k in metrics}}))
    return hub


# ---- the app -------------------------------------------------------------------------------------------
def build_app(hub: ConsoleHub, auth: ConsoleAuth, desk: SupervisorDesk | None = None):
    from fastapi import FastAPI, Request, WebSocketDisconnect
    from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, PlainTextResponse, RedirectResponse

    app = FastAPI(title="talk2escape console", docs_url=None, redoc_url=None, openapi_url=None)
    refused = ("console: token required (open the address printed at start, or send "
               "'Authorization: Bearer TOKEN')")

    @app.middleware("http")
    async def check_token(request: Request, call_next):
        query = request.query_params.get("token")
        if not auth.host_ok(request.headers.get("host")):
            return PlainTextResponse("console: this console answers to loopback names only", status_code=403)
        if not auth.allowed(query, request.cookies.get(COOKIE), request.headers.get("authorization")):
            return PlainTextResponse(refused, status_code=401)
        if auth.required and query is not None and request.method == "GET":
            # the token leaves the address bar at once; the cookie carries the session from now on
            rest = [(k, v) for k, v in request.query_params.multi_items() if k != "token"]
            url = request.url.path + ("?" + urlencode(rest) if rest else "")
            resp = RedirectResponse(url, status_code=303)
            resp.set_cookie(COOKIE, auth.session, httponly=True, samesite="strict")
            return resp
        resp = await call_next(request)
        resp.headers["Cache-Control"] = "no-store"
        resp.headers["X-Content-Type-Options"] = "nosniff"
        resp.headers["Referrer-Policy"] = "no-referrer"
        return resp

    @app.get("/")
    async def index():
        # no inline event handlers and no third-party scripts: the page's own script only
        return HTMLResponse(page_html(), headers={
            "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; "
                                       "script-src 'self' 'unsafe-inline'; connect-src 'self'; frame-ancestors 'none'"})

    @app.get("/api/state")
    async def state():
        return JSONResponse(hub.snapshot())

    @app.get("/api/steps")
    async def steps():
        return JSONResponse([step_summary(r) for r in read_transcript(hub.run_dir)])

    @app.get("/api/steps/{n}")
    async def one_step(n: int):
        for rec in read_transcript(hub.run_dir):
            if rec.get("step") == n:
                return JSONResponse({**step_summary(rec), "prompt": prompt_text(rec),
                                     "reasoning": (rec.get("answer") or {}).get("reasoning")})
        return JSONResponse({"error": f"no step {n} in this run (yet)"}, status_code=404)

    @app.get("/files/{path:path}")
    async def files(path: str):
        if not (path.startswith(SERVED_PREFIXES) or path in SERVED_FILES):
            return PlainTextResponse("console: not served", status_code=404)
        root = hub.run_dir.resolve()
        target = (root / path).resolve()
        if root not in target.parents or not target.is_file():
            return PlainTextResponse("console: no such file", status_code=404)
        return FileResponse(target)

    @app.websocket("/ws")
    async def ws(websocket: WebSocket):
        origin = websocket.headers.get("origin")
        host = websocket.headers.get("host", "")
        if (origin is not None and urlsplit(origin).netloc != host) or not auth.host_ok(host):
            await websocket.close(code=1008)  # before accept: the handshake is refused with HTTP 403
            return
        if not auth.allowed(websocket.query_params.get("token"), websocket.cookies.get(COOKIE),
                            websocket.headers.get("authorization")):
            await websocket.close(code=1008)
            return
        await websocket.accept()
        cid, queue = hub.connect()
        page = f"page-{cid}"
        await websocket.send_text(json.dumps({"type": "hello", "page": page, "t_pub": now_ms(),
                                              "state": hub.snapshot()}))

        async def sender():
            while True:
                await websocket.send_text(await queue.get())

        task = asyncio.create_task(sender())
        try:
            while True:
                raw = await websocket.receive_text()
                reply = await asyncio.to_thread(handle_message, hub, desk, raw, page)
                if reply is not None:
                    await websocket.send_text(json.dumps(reply))
        except WebSocketDisconnect:
            pass
        finally:
            task.cancel()
            hub.disconnect(cid)

    return app


def handle_message(hub: ConsoleHub, desk: SupervisorDesk | None, raw: str, page: str) -> dict | None:
    """One message from a page; the reply goes to that page only (broadcasts go through the hub)."""
    if len(raw) > MAX_MESSAGE_CHARS:
        return {"type": "error", "error": f"message too long ({len(raw)} characters, at most {MAX_MESSAGE_CHARS})"}
    try:
        msg = json.loads(raw)
        kind = msg.get("type")
    except (json.JSONDecodeError, AttributeError):
        return {"type": "error", "error": "messages are JSON objects with a 'type'"}
    if kind == "latency":
        keys = ("step", "kind", "recv_ms", "render_ms")
        entry = {k: msg.get(k) for k in keys if isinstance(msg.get(k), (int, float, str))}
        entry["page"] = page
        if len(hub.latencies) < 10_000:
            hub.latencies.append(entry)
        return None
    if desk is None:
        return {"type": "error", "error": "this console is read-only (a finished run)"}
    try:
        if kind == "answer":
            text = msg.get("text")
            desk.answer(msg.get("id"), None if text in (None, "") else text, msg.get("viewed_steps", []), page)
            return {"type": "ack", "of": "answer"}
        if kind == "halt":
            desk.halt(page)
            return {"type": "ack", "of": "halt"}
        if kind == "estop":
            if hub.on_estop is None:
                return {"type": "error", "error": "no e-stop here: this run has no motors to damp (t2e deploy has)"}
            hub.on_estop(f"e-stop from the console ({page}): damping")
            return {"type": "ack", "of": "estop"}
    except AnswerRejected as exc:
        return {"type": "error", "error": str(exc)}
    return {"type": "error", "error": f"unknown message type {str(kind)[:40]!r}"}


# ---- the server ----------------------------------------------------------------------------------------
class ConsoleServer:
    """uvicorn in a daemon thread. :meth:`start` returns once it listens; :attr:`url` is its address
    (the token is never part of it; :meth:`url_with_token` is for the terminal only)."""

    def __init__(self, hub: ConsoleHub, auth: ConsoleAuth, desk: SupervisorDesk | None = None,
                 host: str = "127.0.0.1", port: int = 8765):
        self.hub, self.auth, self.desk = hub, auth, desk
        self.host, self.port = host, port
        self._server = None
        self._thread: threading.Thread | None = None

    def start(self, timeout: float = 15.0) -> "ConsoleServer":
        import uvicorn

        config = uvicorn.Config(build_app(self.hub, self.auth, self.desk), host=self.host, port=self.port,
                                log_level="warning", access_log=False, lifespan="off", ws="websockets-sansio",
                                ws_max_size=64 * 1024)
        self._server = server = uvicorn.Server(config)
        server.install_signal_handlers = lambda: None  # the run's own Ctrl-C handling stays in charge

        def serve():
            loop = asyncio.new_event_loop()
            asyncio.set_event_loop(loop)
            self.hub.loop = loop
            try:
                loop.run_until_complete(server.serve())
            finally:
                loop.close()

        self._thread = threading.Thread(target=serve, name="t2e-console", daemon=True)
        self._thread.start()
        t0 = time.monotonic()
        while not server.started:
            if not self._thread.is_alive():
                raise OSError(f"could not listen on {self.host}:{self.port} (is the port in use?)")
            if time.monotonic() - t0 > timeout:
                raise OSError(f"uvicorn did not start on {self.host}:{self.port} within {timeout:g} s")
            time.sleep(0.02)
        sock = server.servers[0].sockets[0]
        self.port = sock.getsockname()[1]
        return self

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        if host in ("0.0.0.0", "[::]"):
            host = "127.0.0.1" if host == "0.0.0.0" else "[::1]"
        return f"http://{host}:{self.port}/"

    def url_with_token(self) -> str:
        """The address to open: with a generated token in it (the terminal is the only place it is
        shown); a token the operator chose is not echoed."""
        every = "  (listening on every address: from elsewhere use this machine's)" if self.host in ("0.0.0.0", "::") else ""
        if self.auth.generated:
            return self.url + f"?token={self.auth.token}" + every
        return self.url + ("  (token required: open it once with ?token=YOUR_TOKEN)" if self.auth.required else "") + every

    def stop(self, timeout: float = 5.0) -> None:
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout)


# ---- wiring for t2e run / t2e deploy ------------------------------------------------------------------
class LiveSession:
    """What ``--human web`` adds to a run: the desk (the human channel), the loop's observer, the server."""

    def __init__(self, desk: SupervisorDesk, observer: LiveConsole, server: ConsoleServer):
        self.desk, self.observer, self.server = desk, observer, server

    @property
    def hub(self) -> ConsoleHub:
        return self.observer.hub

    def finish(self, metrics: dict, linger_s: float = 0.5) -> None:
        """Tell the pages the run is over, give them a moment to hear it, stop serving."""
        self.observer.finished(metrics)
        time.sleep(linger_s)
        self.server.stop()


def start_live_console(cfg, run_dir: Path, instruction: str, title: str = "", token: str | None = None,
                       estop_available: bool = False, say: Callable[[str], None] = print) -> LiveSession:
    """Start the console of a live run before the robot moves; ``say`` gets the address (with the token
    where one is needed: the terminal is the only place it is ever shown)."""
    cc = cfg.console
    auth = ConsoleAuth(cc.host, token)
    desk = SupervisorDesk(timeout_s=cfg.dialogue.human_timeout_s, poll_window_s=cc.poll_window_s,
                          max_answer_chars=cc.max_answer_chars)
    hub = ConsoleHub("live", Path(run_dir), instruction=instruction, title=title, estop_available=estop_available)
    observer = LiveConsole(hub, desk, state_period_s=cc.state_period_s)
    server = ConsoleServer(hub, auth, desk, host=cc.host, port=cc.port).start()
    say(f"console: {server.url_with_token()}" + ("  (token generated for this run)" if auth.generated else ""))
    return LiveSession(desk, observer, server)
