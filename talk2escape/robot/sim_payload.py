"""The simulated servo camera for a :class:`~talk2escape.robot.payload_dds.PayloadServer` next to running physics.

Rendering a frame costs tens of milliseconds on a CPU (Mesa EGL: ~85 ms at 320x240 on a loaded
2-core host). Under the physics lock that would stall physics that long, so :class:`SimPayload`
copies MjData under the lock (microseconds) and renders the copy outside it, on a shallow twin of
the ``SimGo2`` that shares the model, the camera-latency history and the fault injector. Servo
commands and reads are short and run under the lock. The renderer (and its GL context) belongs to
the thread that grabs the first frame: grab frames from one thread only (the server's frame thread).
"""

from __future__ import annotations

import copy
import threading

import mujoco

from talk2escape.robot.interface import CameraFrame, ServoState
from talk2escape.robot.sim import SimGo2


class SimPayload:
    def __init__(self, sim: SimGo2, lock: threading.Lock):
        self.sim = sim
        self.lock = lock  # the lock the physics thread holds around ``sim.step()``
        self._twin = copy.copy(sim)  # same model, faults and history; its own MjData and renderer
        self._twin.data = mujoco.MjData(sim.model)
        self._twin._renderer = None

    def command_servo(self, angle: float) -> None:
        with self.lock:
            self.sim.command_servo(angle)

    def read_servo(self) -> ServoState:
        with self.lock:
            return self.sim.read_servo()

    def grab_frame(self) -> CameraFrame:
        with self.lock:
            mujoco.mj_copyData(self._twin.data, self.sim.model, self.sim.data)
            self._twin._servo_goal = self.sim._servo_goal
        return self._twin.grab_frame()

    def close(self) -> None:
        self._twin.close()
