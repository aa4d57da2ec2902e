"""Console benchmark: how soon a supervisor's page shows a capture.

A short simulated episode runs with the web console (``--trigger human --human web``, nobody pressing
anything) while Debian's headless Chromium has the page open. At every capture the server stamps its
``views`` message when it publishes it (the four PNGs are on disk by then); the page stamps the moment
it received the message and the frame after all four images have loaded and been drawn. Both clocks are
this machine's wall clock. The browser shares the CPU with the simulation, as it would on a laptop.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from talk2escape.config import RunConfig

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
CHROMIUM_ARGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
                 "--window-size=1400,1200")


def headless_chromium(profile_dir: Path):
    """Debian's Chromium, headless, through its chromedriver, with a fresh profile in ``profile_dir``."""
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    for path in (CHROMIUM, CHROMEDRIVER):
        if not Path(path).exists():
            raise FileNotFoundError(f"{path} is missing: apt-get install chromium chromium-driver "
                                    "(scripts/setup.sh does it as root)")
    opts = Options()
    opts.binary_location = CHROMIUM
    for arg in (*CHROMIUM_ARGS, f"--user-data-dir={profile_dir}"):
        opts.add_argument(arg)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def _stats(values: list[float]) -> dict:
    if not values:
        return {"n": 0}
    a = np.asarray(values, float)
    return {"n": int(a.size), "p50": round(float(np.percentile(a, 50)), 1), "p95": round(float(np.percentile(a, 95)), 1),
            "max": round(float(a.max()), 1), "mean": round(float(a.mean()), 1)}


def run_console_bench(cfg: RunConfig, episode_id: str = "3", steps: int = 5) -> dict:
    from talk2escape.navigation.episodes import find_episode, load_default_episodes
    from talk2escape.console.server import start_live_console
    from talk2escape.mission.episode import EpisodeRunner

    cfg = cfg.with_overrides({"dialogue.trigger": "human", "dialogue.human": "web", "console.host": "127.0.0.1",
                              "console.port": 0, "navigation.max_steps": steps})
    ep = find_episode(load_default_episodes(), episode_id)
    tmp = Path(tempfile.mkdtemp(prefix="t2e-bench-console-"))
    driver = session = None
    try:
        session = start_live_console(cfg, tmp / "run", ep.text, title=f"episode {ep.episode_id}", say=lambda s: None)
        driver = headless_chromium(tmp / "profile")
        driver.get(session.server.url)
        t0 = time.monotonic()
        while not driver.execute_script("return window.t2eMessages") and time.monotonic() - t0 < 30:
            time.sleep(0.05)  # the page has its first state before the robot moves
        wall0 = time.monotonic()
        out = EpisodeRunner(cfg, ep, tmp / "run", human=session.desk, observer=session.observer).run()
        wall = time.monotonic() - wall0
        time.sleep(1.0)  # the last capture's images load and draw
        page = driver.execute_script("return window.t2eLatency") or []
        reported = list(session.hub.latencies)
    finally:
        if session is not None:
            session.server.stop()
        if driver is not None:
            driver.quit()
        shutil.rmtree(tmp, ignore_errors=True)
    render = [e["render_ms"] for e in page if e.get("kind") == "views"]
    recv = [e["recv_ms"] for e in page if e.get("kind") == "views"]
    return {
        "episode": ep.episode_id, "steps": out.metrics["steps"], "captures": len(out.steps),
        "captures_drawn": len(render), "pages_reported": len(reported),
        "time_to_update_ms": _stats(render),  # server publish -> all four views loaded and drawn
        "time_to_receive_ms": _stats(recv),  # server publish -> the message reached the page
        "goal_ms": 500, "below_goal": bool(render) and max(render) < 500,
        "episode_wall_s": round(wall, 1), "sim_time_s": out.metrics["sim_time_s"],
    }
