"""The web console in a real browser (Debian's headless Chromium through selenium), over a real
``t2e run --trigger human --human web`` episode: the supervisor sees the views, halts the robot, reads
the question, looks back at a past step and types a hint; a second page sees the same question and
loses the race; the hint reaches the transcript and the prompt. Then the read-only console over the
finished folder, and the token rule off loopback.

The screenshot lands in test-output/console.png (ignored by git) and its path is printed.
"""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from talk2escape.bench.console import CHROMEDRIVER, CHROMIUM
from talk2escape.dialogue.supervisor import AnswerRejected, SupervisorDesk

REPO = Path(__file__).resolve().parents[1]
OUTPUT = REPO / "test-output"
EASY_EPISODE = "3"  # house 0, goal visible from the start: three short steps (test_episode.py uses it too)
HINT = "go straight to the gray wardrobe <i>now</i>"  # markup must come out as text

needs_browser = pytest.mark.skipif(not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)),
                                   reason="needs Debian's chromium and chromium-driver (scripts/setup.sh installs them)")


# ---- the desk alone (no browser) ------------------------------------------------------------------
def test_desk_first_answer_wins_and_input_is_limited():
    desk = SupervisorDesk(timeout_s=5.0)
    events = []
    desk.on_event = lambda kind, payload: events.append((kind, payload))
    got = {}
    t = threading.Thread(target=lambda: got.setdefault("a", desk.ask("Which way?")))
    t.start()
    while desk.current is None:
        time.sleep(0.01)
    qid = desk.current.id
    with pytest.raises(AnswerRejected, match="at most 500"):
        desk.answer(qid, "x" * 501, page="page-1")
    desk.answer(qid, "turn\nleft\x07 at the door", viewed_steps=[3, 1, 1, -2, "x"], page="page-1")
    with pytest.raises(AnswerRejected, match="already answered by page-1"):
        desk.answer(qid, "go right", page="page-2")
    t.join(5)
    assert got["a"].text == "turn left at the door" and got["a"].status == "answered"
    assert desk.details() == {"console": {"question_id": qid, "answered_by": "page-1", "viewed_steps": [1, 3]}}
    assert [k for k, _ in events] == ["question", "answered"]


def test_desk_halt_is_an_intervention_at_the_next_poll_and_a_question_times_out():
    desk = SupervisorDesk(timeout_s=0.2)
    desk.set_phase(4, "walking")
    assert desk.poll_intervene(4)[0] is False
    desk.halt("page-9")
    assert desk.halted()
    fire, _, reason = desk.poll_intervene(5)
    assert fire and "Halt during step 4 (walking)" in reason and not desk.halted()
    assert desk.halts[0]["intervention_step"] == 5 and desk.halts[0]["page"] == "page-9"
    ans = desk.ask("Which way?")
    assert ans.text is None and ans.status == "timeout" and ans.latency_s >= 0.15
    with pytest.raises(AnswerRejected, match="timed out"):
        desk.answer(1, "too late")


def test_estop_takes_the_damping_callback_and_foreign_origins_are_refused(tmp_path):
    """The page's E-stop message reaches the hub's e-stop (t2e deploy wires it to UnitreeGo2.trip, the
    watchdog's damping path); a run without motors says so; a WebSocket from another origin is refused."""
    from starlette.testclient import TestClient
    from starlette.websockets import WebSocketDisconnect

    from talk2escape.console.server import ConsoleAuth, ConsoleHub, build_app

    (tmp_path / "transcript.jsonl").write_text("")
    hub = ConsoleHub("live", tmp_path, instruction="<b>walk</b>", estop_available=True)
    client = TestClient(build_app(hub, ConsoleAuth("127.0.0.1"), SupervisorDesk()), base_url="http://127.0.0.1:8765")
    with client.websocket_connect("ws://127.0.0.1:8765/ws") as ws:
        assert ws.receive_json()["state"]["instruction"] == "<b>walk</b>"  # text, escaped by the page
        ws.send_json({"type": "estop"})
        assert "no e-stop here" in ws.receive_json()["error"]
        causes = []
        hub.on_estop = causes.append
        ws.send_json({"type": "estop"})
        assert ws.receive_json() == {"type": "ack", "of": "estop"}
        assert causes == ["e-stop from the console (page-1): damping"]
        ws.send_text("x" * 30_000)
        assert "too long" in ws.receive_json()["error"]
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect("ws://127.0.0.1:8765/ws", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_json()
    # a name rebound to 127.0.0.1 (DNS rebinding) is not a loopback name
    assert client.get("/api/state", headers={"host": "evil.example:8765"}).status_code == 403
    assert client.get("/api/state", headers={"host": "localhost:8765"}).status_code == 200


# ---- the browser --------------------------------------------------------------------------------------
def make_browser(profile: Path):
    from talk2escape.bench.console import headless_chromium

    return headless_chromium(profile)


def wait_for(cond, timeout: float, what: str, poll: float = 0.1):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        out = cond()
        if out:
            return out
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


class T2eProcess:
    """A ``t2e`` command in a child process; its stderr is collected, the console's address read off it."""

    def __init__(self, args: list[str]):
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        self.proc = subprocess.Popen([sys.executable, "-m", "talk2escape.cli.main", *args], cwd=REPO, env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.err: list[str] = []
        self.out = ""
        threading.Thread(target=self._drain_err, daemon=True).start()
        threading.Thread(target=self._drain_out, daemon=True).start()

    def _drain_err(self):
        for line in self.proc.stderr:
            self.err.append(line)

    def _drain_out(self):
        self.out = self.proc.stdout.read()

    def url(self, timeout: float = 60.0) -> str:
        def find():
            for line in self.err:
                if line.startswith("console: http"):
                    return line.split()[1]
            if self.proc.poll() is not None:
                raise AssertionError("t2e exited early:\n" + "".join(self.err))
            return None

        return wait_for(find, timeout, "the console address")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def views_loaded(driver, container: str) -> int:
    return driver.execute_script(
        "return Array.from(document.querySelectorAll('#' + arguments[0] + ' img'))"
        ".filter(i => i.complete && i.naturalWidth > 0).length", container)


async def second_page(ws_url: str, box: dict, stop: threading.Event):
    """Another open page (a plain WebSocket client): sees the question, answers after the browser did."""
    import websockets

    async with websockets.connect(ws_url) as ws:
        while not stop.is_set():
            try:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 0.2))
            except asyncio.TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:  # the run ended and its console with it
                return
            box.setdefault("types", []).append(msg["type"])
            if msg["type"] == "question":
                box["question"] = msg["question"]
            elif msg["type"] == "answered" and "answered" not in box:
                box["answered"] = msg
                await ws.send(json.dumps({"type": "answer", "id": msg["id"], "text": "turn around"}))
            elif msg["type"] == "error":
                box["error"] = msg["error"]


@pytest.fixture(scope="module")
def supervised(tmp_path_factory):
    """One short episode supervised from the page; what the page and the other page saw."""
    if not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)):
        pytest.skip("needs Debian's chromium and chromium-driver (scripts/setup.sh installs them)")
    from selenium.webdriver.common.by import By

    tmp = tmp_path_factory.mktemp("console")
    run_dir = tmp / "run"
    run = T2eProcess(["run", "--episode", EASY_EPISODE, "--trigger", "human", "--human", "web", "--console-port", "0",
                      "--set", "navigation.max_steps=3", "--set", "dialogue.human_timeout_s=90",
                      "--out", str(run_dir), "--json"])
    driver = None
    stop = threading.Event()
    other: dict = {}
    seen: dict = {}
    try:
        url = run.url()
        threading.Thread(target=lambda: asyncio.run(second_page(url.replace("http", "ws") + "ws", other, stop)),
                         daemon=True).start()
        driver = make_browser(tmp / "profile")
        driver.get(url)
        # the current step's four views appear
        wait_for(lambda: views_loaded(driver, "views") == 4, 90, "the four views of the first step")
        seen["first_views_step"] = driver.find_element(By.ID, "viewstep").text
        seen["labels"] = driver.find_element(By.ID, "views").text
        seen["header_before_halt"] = driver.find_element(By.ID, "where").text
        driver.find_element(By.ID, "halt").click()
        seen["header_after_halt"] = driver.find_element(By.ID, "where").text
        # the question appears, with the quick hints
        wait_for(lambda: driver.find_element(By.ID, "ask").get_attribute("class") == "open", 90, "the robot's question")
        seen["question"] = driver.find_element(By.ID, "question").text
        OUTPUT.mkdir(exist_ok=True)
        driver.save_screenshot(str(OUTPUT / "console-question.png"))  # the page while the robot asks
        seen["quick"] = [b.text for b in driver.find_elements(By.CSS_SELECTOR, "#quick button")]
        # look back at step 0 with the scrubber before answering
        wait_for(lambda: views_loaded(driver, "scrubviews") == 4, 30, "the scrubber's views")
        driver.find_element(By.ID, "prev").click()
        wait_for(lambda: driver.find_element(By.ID, "scrubstep").text == "0", 10, "the scrubber on step 0")
        box = driver.find_element(By.ID, "hint")
        box.send_keys(HINT)
        driver.find_element(By.ID, "send").click()
        wait_for(lambda: HINT in driver.find_element(By.ID, "dialogue").text, 30, "the hint in the page's dialogue")
        seen["dialogue"] = driver.find_element(By.ID, "dialogue").text
        seen["markup_elements"] = len(driver.find_elements(By.CSS_SELECTOR, "#dialogue i"))
        wait_for(lambda: "error" in other, 20, "the second page's late answer to be refused")
        wait_for(lambda: "finished" in driver.find_element(By.ID, "where").text, 120, "the end of the episode")
        shot = OUTPUT / "console.png"
        driver.save_screenshot(str(shot))
        print(f"\nconsole screenshots: {shot}, {OUTPUT / 'console-question.png'}")
        seen["latency"] = driver.execute_script("return window.t2eLatency")
        seen["page_text"] = driver.find_element(By.TAG_NAME, "body").text
        run.proc.wait(60)
    finally:
        stop.set()
        if driver is not None:
            driver.quit()
        run.stop()
    assert run.proc.returncode == 0, "".join(run.err)
    records = [json.loads(line) for line in (run_dir / "transcript.jsonl").read_text().splitlines()]
    return {"run_dir": run_dir, "records": records, "seen": seen, "other": other, "shot": shot,
            "metrics": json.loads(run.out), "stderr": "".join(run.err)}


@needs_browser
def test_views_question_and_hint_through_the_page(supervised):
    seen, records = supervised["seen"], supervised["records"]
    assert seen["first_views_step"] == "(step 0)" and "front" in seen["labels"] and "wardrobe" in seen["labels"]
    assert HINT in seen["dialogue"] and seen["markup_elements"] == 0  # shown as typed, never parsed as HTML
    assert seen["quick"] == ["turn left", "turn right", "turn around", "go straight", "very close"]
    asked = [r for r in records if r["exchange"]]
    assert len(asked) == 1
    ex = asked[0]["exchange"]
    assert ex["source"] == "human" and ex["hint"] == HINT and ex["question"] in seen["question"]
    assert ex["latency_s"] > 0  # the person's time, paid in simulated time
    # which past steps the supervisor looked at, logged with the answer
    assert ex["console"]["viewed_steps"] == [0] and ex["console"]["answered_by"].startswith("page-")
    # the hint is in the prompt that followed it (the Navigation Assistance block)
    texts = [b["text"] for b in asked[0]["prompt"]["blocks"] if b["type"] == "text"]
    assert any("Navigation Assistance" in t and HINT in t for t in texts)
    assert supervised["metrics"]["count"] == 1


@needs_browser
def test_halt_raises_an_intervention_at_that_step(supervised):
    records = supervised["records"]
    fired = [r for r in records if r["trigger"]["fire"]]
    assert len(fired) == 1 and fired[0]["trigger"]["kind"] == "human"
    reason = fired[0]["trigger"]["reason"]
    assert "pressed Halt during step" in reason
    clicked = int(reason.split("during step ")[1].split()[0])
    phase = reason.split("(")[1].rstrip(")")
    # pressed before the step's decision point: the intervention is at that step; pressed while it walked:
    # the walk ends at once and the very next decision point asks
    assert fired[0]["step"] == (clicked if phase == "looking" else clicked + 1)
    if phase == "walking":
        assert records[clicked]["waypoint"]["status"] == "halted"
    # the step logged with the Halt is the one the page showed when it was clicked
    shown = {supervised["seen"][k].split(":")[0] for k in ("header_before_halt", "header_after_halt")}
    assert f"step {clicked}" in shown


@needs_browser
def test_a_second_page_sees_the_question_and_the_first_answer_wins(supervised):
    other = supervised["other"]
    assert other["question"]["question"] in supervised["seen"]["question"]
    assert other["answered"]["text"] == HINT
    assert "already answered by page-" in other["error"]


@needs_browser
def test_screenshot_is_saved_and_not_blank(supervised):
    from PIL import Image

    img = np.asarray(Image.open(supervised["shot"]).convert("RGB")).astype(float)
    assert img.shape[0] > 600 and img.shape[1] > 1000
    assert img.std() > 20 and len(np.unique(img.reshape(-1, 3)[::97], axis=0)) > 200  # views, text, map
    lat = supervised["seen"]["latency"]
    assert lat and all(e["kind"] == "views" for e in lat)
    print("time to update after a capture (ms, publish -> drawn):", [round(e["render_ms"], 1) for e in lat])


@needs_browser
def test_the_run_folder_holds_no_console_secret(supervised):
    import yaml

    assert "token=" not in supervised["stderr"]  # loopback: there is no token at all
    console_cfg = yaml.safe_load((supervised["run_dir"] / "config.yaml").read_text())["console"]
    assert "token" not in " ".join(console_cfg) and console_cfg["host"] == "127.0.0.1"


@needs_browser
def test_read_only_console_shows_every_step(supervised, tmp_path):
    from selenium.webdriver.common.by import By

    n = len(supervised["records"])
    proc = T2eProcess(["console", str(supervised["run_dir"]), "--port", "0"])
    driver = None
    try:
        url = proc.url()
        driver = make_browser(tmp_path / "profile")
        driver.get(url)
        wait_for(lambda: "read-only" in driver.find_element(By.ID, "mode").text, 30, "the read-only page")
        wait_for(lambda: f"({n} steps recorded)" in driver.find_element(By.ID, "scrubcount").text, 30, "the steps")
        assert not driver.find_element(By.ID, "controls").is_displayed()  # no Halt on a finished run
        driver.find_element(By.ID, "scrub").send_keys("\ue011")  # Home: step 0
        for step in range(n):
            wait_for(lambda: driver.find_element(By.ID, "scrubstep").text == str(step), 10, f"step {step}")
            wait_for(lambda: views_loaded(driver, "scrubviews") == 4, 10, f"the views of step {step}")
            wait_for(lambda: "## Instruction" in driver.find_element(By.ID, "scrubprompt").text, 10, "the prompt")
            driver.find_element(By.ID, "next").click()
        assert HINT in driver.find_element(By.ID, "dialogue").text
    finally:
        if driver is not None:
            driver.quit()
        proc.stop()


@needs_browser
def test_off_loopback_the_token_is_required(supervised):
    import websockets

    token = "console-test-token-8c1f"
    proc = T2eProcess(["console", str(supervised["run_dir"]), "--host", "0.0.0.0", "--port", "0",
                       "--console-token", token])
    try:
        base = proc.url()
        assert token not in "".join(proc.err)  # a token the operator chose is not echoed
        url = base + f"?token={token}"
        assert httpx.get(base).status_code == 401
        assert httpx.get(base + "api/steps").status_code == 401
        assert httpx.get(base + "api/steps", headers={"Authorization": "Bearer wrong"}).status_code == 401
        ok = httpx.get(base + "api/steps", headers={"Authorization": f"Bearer {token}"})
        assert ok.status_code == 200 and len(ok.json()) == len(supervised["records"])
        # ?token= on the first load: a cookie (not the token itself) and the address without it
        first = httpx.get(url, follow_redirects=False)
        assert first.status_code == 303 and first.headers["location"] == "/"
        cookie = first.cookies["t2e_console"]
        assert token not in cookie
        page = httpx.get(base, cookies={"t2e_console": cookie})
        assert page.status_code == 200 and "talk2escape console" in page.text and token not in page.text
        state = httpx.get(base + "api/state", cookies={"t2e_console": cookie}).text
        assert token not in state

        async def ws_try(headers):
            async with websockets.connect(base.replace("http", "ws") + "ws", additional_headers=headers) as ws:
                return json.loads(await ws.recv())["type"]

        with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
            asyncio.run(ws_try({}))
        assert refused.value.response.status_code == 403
        assert asyncio.run(ws_try({"Cookie": f"t2e_console={cookie}"})) == "hello"
        assert asyncio.run(ws_try({"Authorization": f"Bearer {token}"})) == "hello"
    finally:
        proc.stop()
    for f in supervised["run_dir"].rglob("*"):
        if f.is_file():
            assert token.encode() not in f.read_bytes()
