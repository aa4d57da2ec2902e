"""The Go2's built-in "sport" controller, played by the project's own MPC locomotion.

One state machine serves both places that need a sport service: ``t2e sim serve`` answers Unitree's
sport API with it (the simulated Go2's own controller), and ``t2e deploy --mode lowlevel`` runs it in
a controller process next to the robot, on ``rt/lowcmd``, so that the 500 Hz loop never waits for
the navigation stack (ICP, the tracker's planner, images, the MLLM).
"""

from __future__ import annotations

import math

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.control.gait import min_jerk
from talk2escape.control.locomotion import LocomotionController
from talk2escape.robot import go2
from talk2escape.robot.interface import LowCmd, LowState
from talk2escape.robot.unitree_wire import SPORT_MODE

EULER_LIMITS = (0.75, 0.75, 0.6)  # rad: roll, pitch, yaw of the Go2's Euler command
SPEED_LEVELS = {-1: 0.5, 0: 1.0, 1: 1.5}  # SpeedLevel -> factor on the velocity limits


class SportService:
    """The Go2's built-in sport controller, played by the project's own MPC locomotion.

    States: ``balance`` (the locomotion controller stands, trots and follows Move), ``damp`` (joint
    damping, kp 0), ``stand_down`` (joint interpolation to the lying pose, then held), ``stand_up`` /
    ``recovery`` (the controller's stand-up, ending in balance).
    """

    def __init__(self, cfg: RunConfig, dt: float):
        self.cfg = cfg
        self.dt = dt
        self.ctrl = LocomotionController(cfg.locomotion, dt)
        self.state = "balance"
        self.speed_factor = 1.0
        self.last_move_t = -math.inf
        self._q0 = np.asarray(go2.STAND_Q, float)
        self._t0 = 0.0

    # RPC calls, carried out by the physics thread (t: robot time)
    def damp(self, t: float) -> None:
        self.state = "damp"
        self.ctrl.set_command(0.0, 0.0, 0.0)
        self.ctrl.mode = "passive"

    def balance_stand(self, t: float) -> None:
        if self.ctrl.mode in ("passive", "fallen"):
            self.ctrl.stand_up()  # a lying robot rises first, then balances
        self.state = "balance"

    def stop_move(self, t: float) -> None:
        self.ctrl.set_command(0.0, 0.0, 0.0)
        self.last_move_t = -math.inf

    def stand_up(self, t: float) -> None:
        self.ctrl.set_command(0.0, 0.0, 0.0)
        self.ctrl.orientation_offset[:] = 0.0
        if self.ctrl.mode not in ("balance", "stand_up", "stand_up_pending"):
            self.ctrl.stand_up()
        self.state = "balance"

    def recovery_stand(self, t: float) -> None:
        if self.ctrl.mode in ("fallen", "passive"):  # from whatever pose: roll over, fold, stand
            self.ctrl.set_command(0.0, 0.0, 0.0)
            self.ctrl.orientation_offset[:] = 0.0
            self.ctrl.recover()
            self.state = "balance"
            return
        self.stand_up(t)

    def stand_down(self, t: float, q_now: np.ndarray) -> None:
        self.ctrl.set_command(0.0, 0.0, 0.0)
        self.ctrl.mode = "passive"
        self.state = "stand_down"
        self._q0, self._t0 = np.asarray(q_now, float).copy(), t

    def euler(self, roll: float, pitch: float, yaw: float) -> None:
        lim = EULER_LIMITS
        self.ctrl.orientation_offset[:] = (np.clip(roll, -lim[0], lim[0]), np.clip(pitch, -lim[1], lim[1]),
                                           np.clip(yaw, -lim[2], lim[2]))

    def move(self, t: float, vx: float, vy: float, wz: float) -> None:
        if self.state != "balance" or self.ctrl.mode != "balance":
            return  # as on the Go2: Move does nothing unless it is standing under the sport controller
        f = self.speed_factor
        self.ctrl.set_command(vx * f, vy * f, wz * f)
        self.last_move_t = t

    def speed_level(self, level: int) -> None:
        self.speed_factor = SPEED_LEVELS.get(int(level), 1.0)

    # the 500 Hz tick
    def update(self, state: LowState) -> LowCmd:
        if self.state == "balance" and state.time - self.last_move_t > self.cfg.bridge.move_timeout_s:
            if np.any(self.ctrl.command != 0.0):
                self.ctrl.set_command(0.0, 0.0, 0.0)  # no Move for a while: stop (a dead client must not drive it)
        cmd = self.ctrl.update(state)  # always: its estimator keeps running
        if self.state == "damp":
            return LowCmd(kd=np.full(12, self.cfg.bridge.damping_kd))
        if self.state == "stand_down":
            s, _ = min_jerk(min(1.0, (state.time - self._t0) / self.cfg.bridge.stand_down_time))
            q_des = self._q0 + (go2.LIE_Q - self._q0) * s
            lc = self.cfg.locomotion
            return LowCmd(q=q_des, kp=np.full(12, lc.stand_up_kp), kd=np.full(12, lc.stand_up_kd))
        return cmd

    @property
    def mode_code(self) -> int:
        if self.state == "damp":
            return SPORT_MODE["damping"]
        if self.state == "stand_down":
            return SPORT_MODE["lie_down"]
        m = self.ctrl.mode
        if m in ("stand_up", "stand_up_pending", "recovering", "recover_pending"):
            return SPORT_MODE["recovery_stand"]
        if m in ("passive", "fallen", "init"):
            return SPORT_MODE["damping"]
        return SPORT_MODE["locomotion"] if np.any(self.ctrl.command != 0.0) else SPORT_MODE["balance_stand"]

    @property
    def gait_type(self) -> int:
        return 1 if getattr(self.ctrl.gait, "name", "stand") == "trot" else 0
