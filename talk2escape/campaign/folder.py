"""What every resumable job folder needs: one process at a time in it, and workers that die with their parent."""

from __future__ import annotations

import fcntl
import os
import threading
import time
from pathlib import Path


class CampaignError(ValueError):
    """A campaign cannot start (folder in use, another configuration); the message says what to do."""


def watch_parent(parent_pid: int) -> None:
    """A worker whose parent (a campaign, a study) was killed stops too (else a re-run would race with it)."""
    def watch():
        while True:
            if os.getppid() != parent_pid:
                os._exit(70)
            time.sleep(0.5)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


class FolderLock:
    """An exclusive lock on a campaign folder: two processes never run the same campaign at once."""

    def __init__(self, folder: Path, command: str = "t2e eval"):
        self.path = folder / ".lock"
        self.command = command
        self._f = None

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "w")
        try:
            fcntl.flock(self._f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._f.close()
            raise CampaignError(f"{self.path.parent}: another {self.command} is running in this folder") from None
        return self

    def __exit__(self, *exc):
        fcntl.flock(self._f, fcntl.LOCK_UN)
        self._f.close()
        return False
