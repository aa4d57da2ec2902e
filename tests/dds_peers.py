"""Start `t2e sim serve` and other DDS peers as subprocesses (Unitree SDK2 allows one domain per process)."""
from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
_counter = itertools.count()


def unique_domain() -> int:
    """A DDS domain id no other test of this run uses (0 is the real robot's; stay clear of it)."""
    return 1 + (os.getpid() * 7 + next(_counter) * 13) % 200


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    e.setdefault("MUJOCO_GL", "egl")
    e["PYTHONUNBUFFERED"] = "1"
    return e


class Bridge:
    """`t2e sim serve` in a subprocess; waits for its ready line."""

    def __init__(self, domain: int, *args: str, timeout: float = 120.0):
        self.domain = domain
        cmd = [PY, "-m", "talk2escape.cli.main", "sim", "serve", "--network", "lo", "--domain-id", str(domain), *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, errors="replace", env=env(),
                                     cwd=ROOT)
        self.stderr_lines: list[str] = []
        self.stdout_lines: list[str] = []
        self._err = threading.Thread(target=self._drain_err, daemon=True)
        self._err.start()
        deadline = time.monotonic() + timeout
        self.ready_line = None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                if self.proc.poll() is not None:
                    break
                continue
            if "ready" in line:
                self.ready_line = line.strip()
                break
        self._out = threading.Thread(target=self._drain_out, daemon=True)
        self._out.start()
        if self.ready_line is None:
            self.kill()
            raise RuntimeError("t2e sim serve did not become ready:\n" + "".join(self.stderr_lines[-30:]))

    def _drain_out(self) -> None:
        for line in self.proc.stdout:  # a pipe nobody reads would block the bridge once it is full
            self.stdout_lines.append(line)

    def _drain_err(self) -> None:
        for line in self.proc.stderr:
            self.stderr_lines.append(line)

    def stop(self, sig=signal.SIGINT, timeout: float = 20.0) -> dict:
        """Stop it with a signal; return the summary it prints."""
        from talk2escape.sim.bridge_process import stop_serve

        return stop_serve(self.proc, self._err, self.stderr_lines, sig, timeout)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def run_py(script: str, *args, timeout: float = 120.0, extra_env: dict | None = None) -> subprocess.CompletedProcess:
    e = env()
    e.update(extra_env or {})
    return subprocess.run([PY, str(ROOT / "tests" / "dds" / script), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=e, cwd=ROOT)


def start_truth(domain: int, path: Path, seconds: float) -> subprocess.Popen:
    return subprocess.Popen([PY, str(ROOT / "tests" / "dds" / "truth_recorder.py"), str(domain), str(path),
                             str(seconds)], env=env(), cwd=ROOT)


def read_truth(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def last_json(stdout: str) -> dict:
    for line in reversed(stdout.strip().splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise AssertionError(f"no JSON in output:\n{stdout[-2000:]}")
