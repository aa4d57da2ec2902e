"""The field wiring of the Talk2Escape loop: the real Go2 (or `t2e sim serve`) over DDS, no ground truth.

Same loop (:class:`~talk2escape.mission.loop.Talk2EscapeLoop`), robot stack, agent, monitor and
dialogue code as ``t2e run``; what changes is what is wired in:

* the robot is :class:`~talk2escape.robot.unitree.UnitreeGo2` with the payload topics;
* ``lowlevel``: our MPC locomotion over ``rt/lowcmd`` after the sport service is released;
  ``sport``: the tracker's velocity commands go out as ``SportClient.Move`` to the Go2's own controller;
* the hints come from a person (terminal), or from the straight-line oracle on the *estimate* when
  the operator measured the goal on site (``--goal X,Y`` in the start frame: x forward, y left);
* the map frame is the start frame; the run folder holds the estimate only.

Order of events: pre-flight (nothing moves: fresh ``rt/lowstate`` at >= ``deploy.min_state_rate_hz``,
IMU sane, battery and motor temperatures, payload answering, MLLM reachable), release or take the
sport service, stand up, the episode, sit down. A watchdog (robot/unitree.py) damps the motors on a
stale state, a fall, a joint past its limits, L2+B or a diverging estimate; Ctrl-C/SIGTERM ends the
episode, then the robot sits and damps.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.dialogue.hints import HumanHintSource, OracleHintSource
from talk2escape.dialogue.human import HumanChannel
from talk2escape.dialogue.oracle import make_oracle
from talk2escape.navigation.mllm.factory import make_client
from talk2escape.dialogue.translator import OfflineStandIn
from talk2escape.navigation.offline_agent import OfflineMllm
from talk2escape.navigation.stack import RobotStack
from talk2escape.robot import go2
from talk2escape.robot.interface import grab_depth
from talk2escape.mission.map_frame import AlignedEstimate
from talk2escape.mission.loop import GoalRequired, LoopStop, StopFlag, Talk2EscapeLoop, \
    euclidean_goal_distance
from talk2escape.mission.recorder import RunRecorder


class PreflightError(RuntimeError):
    """A pre-flight check failed; nothing has moved. The message names the check."""


class DeployError(RuntimeError):
    """The deployment cannot start (configuration, robot not usable), or lost the robot (``moved``)."""

    def __init__(self, message: str, moved: bool = False):
        super().__init__(message)
        self.moved = moved


@dataclass
class Check:
    name: str
    ok: bool
    detail: str


@dataclass
class DeployOutcome:
    exit_reason: str
    safety_stop: bool  # the watchdog damped the motors (the command exits non-zero)
    interrupted: bool
    metrics: dict
    run_dir: Path
    preflight: list[Check] = field(default_factory=list)
    failed: bool = False  # ended by a fault that is not a safety stop (the payload went silent)

    def as_json(self) -> dict:
        return {"steps": self.metrics.get("steps", 0), "stop_called": self.metrics.get("stop_called", False),
                "exit_reason": self.exit_reason, "safety_stop": self.safety_stop, "run_dir": str(self.run_dir)}


# ---- pre-flight ----------------------------------------------------------------------------------
def check_mllm(cfg: RunConfig, client) -> Check:
    """One cheap call that proves the configured MLLM answers (the offline stand-in always does)."""
    m = cfg.mllm
    if m.backend in ("offline", "replay"):
        return Check("mllm", True, f"{m.backend} backend: no network")
    if m.backend == "openai":
        import json
        import os
        import urllib.error
        import urllib.request

        from talk2escape.navigation.mllm.factory import key_var

        base = (m.base_url or "https://api.openai.com/v1").rstrip("/")
        var = key_var(m)
        headers = {}
        if var:
            key = os.environ.get(var)
            if not key:
                return Check("mllm", False, f"the MLLM key variable {var} is not set (mllm.api_key_env)")
            headers["Authorization"] = f"Bearer {key}"
        req = urllib.request.Request(f"{base}/models", headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=min(10.0, m.timeout_s)) as resp:
                json.loads(resp.read() or b"{}")
            return Check("mllm", True, f"{base} answered GET /models")
        except urllib.error.HTTPError as exc:
            if exc.code in (401, 403):
                return Check("mllm", False, f"MLLM server {base} refused the key in {var} (HTTP {exc.code})")
            return Check("mllm", True, f"{base} answered (HTTP {exc.code} on /models)")  # reachable
        except (urllib.error.URLError, OSError, ValueError) as exc:
            reason = getattr(exc, "reason", exc)
            return Check("mllm", False, f"MLLM server {base} is unreachable ({reason}); check mllm.base_url")
    if m.backend == "gemini":
        import os

        var = m.api_key_env or "GEMINI_API_KEY"
        if not os.environ.get(var):
            return Check("mllm", False, f"the Gemini key variable {var} is not set")
        try:
            import google.genai  # noqa: F401
        except ImportError:
            return Check("mllm", False, "google-genai is not installed: pip install '.[gemini]'")
        return Check("mllm", True, "gemini key present")
    return Check("mllm", False, f"mllm.backend {m.backend!r} cannot be checked")


def preflight(cfg: RunConfig, robot, payload, client) -> list[Check]:
    """Everything that must hold before anything moves; raises PreflightError naming the first failure.
    Without a ``payload`` or an MLLM ``client`` (a run that only moves the legs) those checks are left out."""
    from talk2escape.robot.unitree import RobotConnectionError
    from talk2escape.robot.unitree_wire import quat_to_rpy

    dc = cfg.deploy
    checks: list[Check] = []

    def need(check: Check) -> None:
        check.ok = bool(check.ok)
        checks.append(check)
        if not check.ok:
            raise PreflightError(f"pre-flight: {check.name}: {check.detail}")

    try:
        robot.wait_for_state(timeout=2.0)
    except RobotConnectionError as exc:
        need(Check("rt/lowstate", False, str(exc)))
    rate = robot.measure_state_rate(dc.preflight_window_s)
    age = robot.freshest_state_age()
    need(Check("rt/lowstate", rate >= dc.min_state_rate_hz and age < dc.stale_state_s,
               f"{rate:.0f} Hz, newest {age * 1e3:.0f} ms old (need >= {dc.min_state_rate_hz:g} Hz, fresher than "
               f"{dc.stale_state_s * 1e3:.0f} ms)"))
    d = robot.latest
    qn = float(np.linalg.norm(d.quaternion))
    g = float(np.linalg.norm(d.accelerometer))
    w = float(np.linalg.norm(d.gyroscope))
    roll, pitch, _ = quat_to_rpy(d.quaternion / max(qn, 1e-9))
    upright = max(abs(roll), abs(pitch)) < dc.max_tilt_rad  # a robot on its side must be set on its belly first
    need(Check("imu", abs(qn - 1.0) < 0.05 and 7.0 < g < 12.5 and w < 1.0 and upright and
               bool(np.all(np.isfinite(d.quaternion))),
               f"|q| {qn:.3f}, |a| {g:.2f} m/s^2, |w| {w:.2f} rad/s, roll {math.degrees(roll):.0f} deg, "
               f"pitch {math.degrees(pitch):.0f} deg"))
    need(Check("battery", d.bms_soc >= dc.min_battery_soc,
               f"{d.bms_soc} % at {d.power_v:.1f} V (need >= {dc.min_battery_soc} %)"))
    hot = int(np.argmax(d.motor_temperature))
    need(Check("motor temperature", float(d.motor_temperature[hot]) <= dc.max_motor_temperature_c,
               f"hottest {go2.MOTOR_NAMES[hot]} at {d.motor_temperature[hot]:.0f} C "
               f"(limit {dc.max_motor_temperature_c:g} C)"))
    lost = np.nonzero(d.motor_lost)[0]
    need(Check("motors", len(lost) == 0, "all 12 answering" if len(lost) == 0 else
               f"lost packets on {', '.join(go2.MOTOR_NAMES[i] for i in lost)}"))
    if payload is not None:
        try:
            payload.wait_ready(timeout=dc.payload_timeout_s)
            need(Check("payload", True, "servo state and camera frames arriving"))
        except Exception as exc:  # noqa: BLE001 - PayloadTimeout and DDS errors alike
            need(Check("payload", False, str(exc)))
    if client is not None:
        need(check_mllm(cfg, client))
    return checks


# ---- the deployment ------------------------------------------------------------------------------
class _FieldRobot:
    """UnitreeGo2 as the loop sees it: a watchdog trip ends the loop (LoopStop) instead of escaping it."""

    def __init__(self, robot):
        self._robot = robot
        self.dt = robot.dt

    def __getattr__(self, name):
        return getattr(self._robot, name)

    @property
    def time(self) -> float:
        return self._robot.time

    def read_state(self):
        from talk2escape.robot.unitree import SafetyStop

        try:
            return self._robot.read_state()
        except SafetyStop as exc:
            raise LoopStop(exc.cause) from None

    def step(self) -> None:
        from talk2escape.robot.unitree import SafetyStop

        try:
            self._robot.step()
        except SafetyStop as exc:
            raise LoopStop(exc.cause) from None

    def write_command(self, cmd) -> None:
        self._robot.write_command(cmd)

    def command_servo(self, angle: float) -> None:
        self._robot.command_servo(angle)

    def read_servo(self):
        return self._robot.read_servo()

    def grab_frame(self):
        return self._robot.grab_frame()

    def grab_depth(self):
        return grab_depth(self._robot)  # the depth stream alone where the robot has one


class Deployment:
    """`t2e deploy`: pre-flight, take the motors, stand, run one episode, sit."""

    def __init__(self, cfg: RunConfig, network: str, domain_id: int, instruction: str, run_dir: str | Path,
                 goal: tuple[float, float] | None = None, hints: str = "human", human: HumanChannel | None = None,
                 progress: Callable[[str], None] | None = None, console=None):
        """``console``: the web console of ``--human web`` (a runner.console.LiveSession): ``human`` is then its
        desk; the loop feeds its pages, its Halt ends a walk, its E-stop trips the robot like the watchdog."""
        if not instruction.strip():
            raise DeployError("--instruction: empty instruction")
        if hints == "oracle" and goal is None:
            raise DeployError("--hints oracle: the straight-line oracle needs the goal (--goal X,Y, metres from "
                              "where the robot stands, x forward, y left)")
        if hints not in ("human", "oracle"):
            raise DeployError(f"--hints {hints!r}: human | oracle")
        if cfg.dialogue.oracle == "geodesic" and hints == "oracle":
            raise DeployError("dialogue.oracle=geodesic needs the house's map, which the field does not have; "
                              "use dialogue.oracle=euclidean")
        if cfg.dialogue.pose_source == "ground_truth":
            raise DeployError("dialogue.pose_source=ground_truth: there is no ground truth in the field (use fused)")
        self.cfg = cfg
        self.network, self.domain_id = network, domain_id
        self.instruction = instruction
        self.run_dir = Path(run_dir)
        self.goal = goal
        self.hints_kind = hints
        self.human = human
        self.progress = progress or (lambda msg: None)
        self.console = console
        self.stop_flag = StopFlag()
        self.payload_failed = False
        self.lowlevel = cfg.deploy.mode == "lowlevel"
        self.fall_log: list[dict] = []  # every fall: when, the estimate's tilt, recovered or not, time lost
        self._down_since: float | None = None
        self.fall_time_lost = 0.0

    # -- phases ----------------------------------------------------------------------------------
    def run(self) -> DeployOutcome:
        from talk2escape.mission.deploy_controller import TOPIC_LOCAL_SPORTMODESTATE, ControllerProcess
        from talk2escape.robot.capture import ServoSweepTimeout
        from talk2escape.robot.payload_dds import PayloadClient, PayloadTimeout
        from talk2escape.robot.sport_rpc import LOCAL_SPORT_SERVICE, sport_client
        from talk2escape.robot.unitree import RobotConnectionError, SportModeLocomotion, UnitreeGo2
        from talk2escape.robot.unitree_dds import LatestSample, raise_priority
        from talk2escape.robot.unitree_wire import SPORT_MODE, SPORT_MODE_STATE_WIRE, decode_sportmodestate

        cfg = self.cfg
        sys.setswitchinterval(0.0005)  # the listener and watchdog threads must not wait 5 ms for the GIL
        # in low level the controller process gets the real-time priority; this one, the tracker's loop,
        # still comes before whatever else shares the machine
        note = raise_priority(cfg.deploy.navigation_nice if self.lowlevel else cfg.deploy.nice)
        if note:
            self.progress(note)
        # this process reads the robot (time, IMU, watchdog) and never writes rt/lowcmd itself: in low
        # level the MPC runs in a controller process of its own (mission/deploy_controller.py)
        robot = UnitreeGo2(cfg, self.network, self.domain_id, lowlevel=False,
                           stale_limit_s=cfg.deploy.link_timeout_s, rate_hz=cfg.deploy.navigation_rate_hz)
        self.robot = robot
        if self.console is not None:
            # the console's E-stop takes the watchdog's own path: damping at once, latched; the loop's next
            # tick raises SafetyStop, the run ends as a safety stop (exit status 1) naming the e-stop
            self.console.hub.on_estop = robot.trip
        payload = PayloadClient(timeout_s=cfg.deploy.payload_timeout_s)
        robot.payload = payload
        if self.lowlevel:
            sc = sport_client(LOCAL_SPORT_SERVICE)
            from unitree_sdk2py.idl.unitree_go.msg.dds_ import SportModeState_

            state = LatestSample(TOPIC_LOCAL_SPORTMODESTATE, SportModeState_,
                                 lambda b: decode_sportmodestate(SPORT_MODE_STATE_WIRE.from_bytes(b)))
            robot._sport_client = sc  # a trip here damps through our controller
        else:
            sc, state = robot.sport_client(), None
        loco = SportModeLocomotion(robot, sc, state)
        robot.recovering = lambda: loco.sport_mode in (SPORT_MODE["recovery_stand"], SPORT_MODE["damping"])
        self.recorder = RunRecorder(self.run_dir, cfg)
        client = make_client(cfg.mllm, self.run_dir, offline=OfflineStandIn(OfflineMllm()))
        stack = RobotStack(_FieldRobot(robot), cfg, loco=loco)
        pose = AlignedEstimate(stack)  # map frame = where the robot stands when the loop starts
        goal_distance = euclidean_goal_distance(self.goal) if self.goal is not None else None
        if self.hints_kind == "oracle":
            hints = OracleHintSource(make_oracle(cfg), pose.pose, self.goal)
        else:
            channel = self.human or HumanChannel(timeout_s=cfg.dialogue.human_timeout_s,
                                                 intervene_timeout_s=cfg.dialogue.human_poll_timeout_s)
            hints = HumanHintSource(channel, timeout_s=cfg.dialogue.human_timeout_s,
                                    view_paths=self.recorder.view_paths)
        self.controller = None
        hooks = [self.stop_flag, self._estimator_guard(stack), self._controller_guard]
        try:
            loop = Talk2EscapeLoop(
                cfg, stack, self.instruction, pose, hints, client, self.recorder,
                goal_distance=goal_distance,
                human_poll=hints.poll_intervene if cfg.dialogue.trigger == "human" and hasattr(
                    hints, "poll_intervene") else None,
                fall_check=lambda: self._fall_check(stack), tick_hooks=hooks,
                realtime=True, title=f"deploy: {self.instruction}", progress=self.progress,
                stop_on=(ServoSweepTimeout, PayloadTimeout),
                observer=self.console.observer if self.console is not None else None,
                halt=self.console.desk.halted if self.console is not None else None)
        except (GoalRequired, ValueError) as exc:
            robot.close()
            raise DeployError(str(exc)) from None
        self.preflight_checks = preflight(cfg, robot, payload, client)
        for c in self.preflight_checks:
            self.progress(f"pre-flight {c.name}: ok ({c.detail})")
        self._install_signals()
        try:
            if self.lowlevel:
                self.controller = ControllerProcess(cfg, self.network, self.domain_id, on_log=self.recorder.mcap.lowlevel)
                self.controller.start(timeout=cfg.deploy.release_timeout_s + 30.0)
                robot.external_trip = self.controller.poll
                self.progress("sport service released; our MPC controller holds the motors")
            robot.arm()
            self._stand_up(stack, loco, sc)
            out = loop.run()
            if isinstance(out.stopped_by, (ServoSweepTimeout, PayloadTimeout)):
                self.payload_failed = True  # the payload went silent mid-run: sit down, report, exit 1
        except RobotConnectionError as exc:
            robot.trip(f"{exc}: damping")
            if self.controller is not None:
                self.controller.stop(sit=False)
            raise DeployError(str(exc), moved=True) from None
        except LoopStop as stop:  # raised while standing up
            out = loop._outcome([], False, stop.reason, stop, 0.0)
        except BaseException as exc:  # a bug or an interrupt we did not plan for: damp before anything else
            robot.trip(f"unexpected {type(exc).__name__}: damping")
            if self.controller is not None:
                self.controller.stop(sit=False)
            raise
        if self.controller is not None and self.controller.poll() is not None and robot.tripped is None:
            robot.tripped = self.controller.tripped
        safety = robot.tripped is not None
        if safety and "(a fall)" in robot.tripped and not self.fall_log:  # the watchdog saw it first
            self.fall_log.append({"time": round(robot.time, 3), "cause": robot.tripped, "recovered": False})
        final = self._sit_down(sc, sit=not safety)
        metrics = loop.summary(out)
        metrics.update(exit_reason=out.exit_reason, safety_stop=safety, mode=cfg.deploy.mode,
                       network=self.network, domain_id=self.domain_id, goal=list(self.goal) if self.goal else None,
                       hints=self.hints_kind, navigation_ticks=robot.stats.ticks,
                       navigation_overruns=robot.stats.overruns, controller=final,
                       preflight=[c.__dict__ for c in self.preflight_checks],
                       auto_recover=cfg.deploy.auto_recover, falls=len(self.fall_log),
                       recoveries=sum(f["recovered"] for f in self.fall_log),
                       fall_time_lost_s=round(self.fall_time_lost, 2), fall_log=self.fall_log)
        self.recorder.finish(metrics, out.estimate, out.waypoints, out.trigger_points)
        robot.close()
        return DeployOutcome(out.exit_reason, safety, self.stop_flag.reason is not None, metrics, self.run_dir,
                             self.preflight_checks, failed=self.payload_failed)

    def _controller_guard(self, t: float) -> None:
        """The controller process's watchdog damped the motors (or the process died): end the run."""
        if self.controller is not None:
            cause = self.controller.poll()
            if cause is not None:
                self.robot.tripped = self.robot.tripped or cause
                raise LoopStop(cause)

    def _install_signals(self) -> None:
        def on_signal(signum, frame):
            name = signal.Signals(signum).name
            self.stop_flag.request(f"interrupted by {name}: sitting down")

        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                signal.signal(sig, on_signal)
            except ValueError:  # not the main thread (tests): the caller handles signals
                pass

    def _estimator_guard(self, stack: RobotStack):
        from talk2escape.robot.unitree import TIPPING_RAD

        limit = self.cfg.deploy.max_estimate_speed
        robot = self.robot

        over_since: list[float | None] = [None]

        def guard(t: float) -> None:
            est = stack.loco.estimate
            if est is None:
                return
            speed = float(np.linalg.norm(est.vel[:2]))
            # a push or a fall moves the trunk this fast for a moment, a tumble for longer (with --auto-recover
            # the run goes on through it); a diverged estimate stays there
            tipped = max(abs(float(est.rpy[0])), abs(float(est.rpy[1]))) > TIPPING_RAD
            if speed <= limit or (self.cfg.deploy.auto_recover and (
                    self._down_since is not None or tipped or robot.recovering())):
                over_since[0] = None
            elif over_since[0] is None:
                over_since[0] = t
            held = over_since[0] is not None and t - over_since[0] >= self.cfg.deploy.estimate_speed_hold_s
            if not np.all(np.isfinite(est.pos)) or held:
                cause = f"estimator diverged (speed {speed:.1f} m/s, limit {limit:g}): damping"
                robot.trip(cause)
                raise LoopStop(cause)

        return guard

    def _fall_check(self, stack: RobotStack):
        """The loop's fall check. Without ``--auto-recover`` the first fall ends the run (the watchdogs damp
        the motors); with it the robot gets up again (our controller's recovery stand in low level, the
        sport service's RecoveryStand otherwise) and the run goes on, unless it is still down after
        ``deploy.recovery_timeout_s``."""
        from talk2escape.robot.unitree_wire import SPORT_MODE

        dc = self.cfg.deploy
        est = stack.loco.estimate
        if est is None:
            return None
        roll, pitch = float(est.rpy[0]), float(est.rpy[1])
        t = self.robot.time
        tilted = max(abs(roll), abs(pitch)) > dc.max_tilt_rad
        if tilted and self._down_since is None:
            self._down_since = t
            self.fall_log.append({"time": round(t, 3), "rpy_est": [round(roll, 3), round(pitch, 3)],
                                  "recovered": False})
            if dc.auto_recover:
                self.progress(f"fall at t={t:.1f} s (roll {math.degrees(roll):.0f} deg, pitch "
                              f"{math.degrees(pitch):.0f} deg): recovery stand")
                if not self.lowlevel:  # our controller recovers by itself; the Go2's own service is asked
                    stack.loco.sc.RecoveryStand()
        if self._down_since is None:
            return None
        if not dc.auto_recover:  # the watchdogs damp at the same tilt; whichever sees it first ends the run
            from talk2escape.robot.unitree import tilt_cause

            self.robot.trip(tilt_cause(roll, pitch, dc.max_tilt_rad))
            return self.fall_log[-1]
        standing = (SPORT_MODE["balance_stand"], SPORT_MODE["locomotion"])
        if max(abs(roll), abs(pitch)) < 0.3 and stack.loco.sport_mode in standing:
            lost = t - self._down_since
            self.fall_log[-1].update(recovered=True, time_lost_s=round(lost, 2))
            self.fall_time_lost += lost
            self._down_since = None
            self.progress(f"standing again after {lost:.1f} s: the run goes on")
            if not self.lowlevel:
                stack.loco.sc.BalanceStand()
            return None
        if t - self._down_since > dc.recovery_timeout_s:
            self.robot.trip(f"fallen and not standing after {dc.recovery_timeout_s:g} s: damping")
            return self.fall_log[-1]
        return None

    def _stand_up(self, stack: RobotStack, loco, sc) -> None:
        """StandUp, BalanceStand, then wait until the controller reports it balances."""
        from talk2escape.robot.unitree_wire import SPORT_MODE

        for name in ("StandUp", "BalanceStand"):
            code = getattr(sc, name)()
            if code != 0:
                self.robot.trip(f"sport {name} failed (code {code}): damping")
                raise LoopStop(f"sport {name} failed (code {code}): is the controller running? damping")
        t0 = time.monotonic()
        standing = (SPORT_MODE["balance_stand"], SPORT_MODE["locomotion"])
        while loco.sport_mode not in standing or time.monotonic() - t0 < 0.5 or self._down_since is not None:
            stack.tick()
            if self.stop_flag.reason is not None:
                raise LoopStop(self.stop_flag.reason)
            self._controller_guard(0.0)
            # a robot knocked over while it stands up is a fall like any other: damped, or (with
            # --auto-recover) stood up again and counted, before the run starts
            if self._fall_check(stack) is not None:
                raise LoopStop(self.robot.tripped or "a fall while standing up: damping")
            if time.monotonic() - t0 > self.cfg.deploy.stand_up_timeout_s and self._down_since is None:
                self.robot.trip("the robot did not stand up in time: damping")
                raise LoopStop(f"stand-up did not finish within {self.cfg.deploy.stand_up_timeout_s:g} s: damping")
        stack.hold()

    def _sit_down(self, sc, sit: bool):
        """Lie down and damp (after a watchdog stop: damping only, no movement)."""
        sit = sit and self.cfg.deploy.sit_down
        if self.controller is not None:
            final = self.controller.stop(sit=sit)
            self.controller.finish_log()  # the last 500 Hz batches into log.mcap before it closes
            return final
        if sit:
            try:
                sc.Move(0.0, 0.0, 0.0)
                sc.StandDown()
                time.sleep(self.cfg.bridge.stand_down_time + 0.3)
                sc.Damp()
            except Exception as exc:  # noqa: BLE001 - the robot may have gone away
                self.robot.trip(f"sitting down failed ({exc}): damping")
        return None
