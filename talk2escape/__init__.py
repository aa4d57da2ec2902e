"""talk2escape: a Unitree Go2 that follows language with a zero-shot MLLM and escapes through dialogue."""

import os as _os

# Headless machines render through Mesa's EGL; must be set before mujoco is first imported.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
