"""``t2e sim serve`` as a child process, for a benchmark or a campaign that plays a robot beside its client."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time


class BridgeProcess:
    """A running ``t2e sim serve --network lo``; its output is drained (a full pipe would stall its physics)."""

    def __init__(self, domain: int, args: list[str], timeout: float = 120.0):
        cmd = [sys.executable, "-m", "talk2escape.cli.main", "sim", "serve", "--network", "lo", "--domain-id",
               str(domain), *args]
        env = dict(os.environ)
        env.setdefault("MUJOCO_GL", "egl")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                                     text=True, env=env)
        self.stderr_lines: list[str] = []
        self._err = threading.Thread(target=self._drain, args=(self.proc.stderr, self.stderr_lines), daemon=True)
        self._err.start()
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            line = self.proc.stdout.readline()
            if "ready" in line:
                threading.Thread(target=self._drain, args=(self.proc.stdout, []), daemon=True).start()
                return
            if not line and self.proc.poll() is not None:
                break
        self.proc.kill()
        self._err.join(timeout=5)
        raise RuntimeError("t2e sim serve did not start: " + "".join(self.stderr_lines)[-2000:])

    @staticmethod
    def _drain(stream, lines: list[str]) -> None:
        for line in stream:
            lines.append(line)

    def stop(self, timeout: float = 30.0) -> dict:
        """SIGINT, then the summary the bridge prints as it stops ({} if it printed none)."""
        return stop_serve(self.proc, self._err, self.stderr_lines, signal.SIGINT, timeout)


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 30.0) -> None:
    """Send ``sig`` to a running process and wait for it; kill it after ``timeout`` s."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def stop_serve(proc: subprocess.Popen, err_reader: threading.Thread, stderr_lines: list[str],
               sig: int = signal.SIGINT, timeout: float = 30.0) -> dict:
    """Stop a ``t2e sim serve`` process with ``sig`` (killed after ``timeout`` s), let its stderr reader finish,
    and return the summary it printed as it stopped ({} if none)."""
    stop_process(proc, sig, timeout)
    err_reader.join(timeout=10)
    for line in reversed(stderr_lines):
        if line.startswith("t2e sim serve: stopped "):
            return json.loads(line[len("t2e sim serve: stopped "):])
    return {}
