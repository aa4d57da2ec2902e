"""Drive an excitation plan on a robot and log what the deploy side sees.

:func:`run_plan` is the loop ``t2e sysid collect`` runs in its controller process, over any
:class:`~talk2escape.robot.interface.Robot`: the Unitree Go2 over DDS (the bridge or the real robot) or, for
tests and quick studies, the simulated Go2 in this process (:func:`collect_in_process`). Every tick it reads
the state(s), updates the onboard estimator, sends ``plan.command(t)`` and logs both; the result is a
:class:`~talk2escape.validation.log.RobotLog` that holds only what a robot's own log can hold.
"""

from __future__ import annotations

import sys
from typing import Callable

import numpy as np

from talk2escape.control.estimation import KalmanEstimator
from talk2escape.control.kinematics import LegKinematics
from talk2escape.mission.lowlevel_log import TOPIC_CMD, TOPIC_ESTIMATE, TOPIC_STATE, LowLevelBuffer
from talk2escape.validation.excitation import ExcitationPlan
from talk2escape.validation.log import RobotLog, robot_log_from_topics


SETTLE_S = 2.0  # s of stand hold between standing up and the plan (the trunk's sway dies out)
SERVO_EVERY_TICKS = 5  # 100 Hz: the payload link's servo rate (bridge.servo_rate_hz)


class PlanAborted(RuntimeError):
    """The plan stopped early (a trip, a fall, the operator); the log holds what ran."""


def warm_estimator(robot) -> tuple[LegKinematics, KalmanEstimator]:
    """The onboard estimator, built and run once before anything moves: its first update compiles kernels, which
    inside the 500 Hz loop would starve the link watchdog."""
    kin = LegKinematics()
    est = KalmanEstimator(dt=robot.dt)
    state = robot.read_state()
    est.update(state, kin.compute(state.q, state.dq))
    return kin, KalmanEstimator(dt=robot.dt)


def warm_walker(cfg, robot, plan: ExcitationPlan):
    """The locomotion controller that walks a plan's walk segments (None for a plan that never walks), its
    kernels compiled on the current state before the 500 Hz loop needs them."""
    if not plan.walks:
        return None
    from talk2escape.control.locomotion import LocomotionController

    LocomotionController(cfg.locomotion, robot.dt).update(robot.read_state())  # compiles; then a fresh one
    return LocomotionController(cfg.locomotion, robot.dt)


def run_plan(robot, plan: ExcitationPlan, *, buffer: LowLevelBuffer, on_tick: Callable[[int], None] | None = None,
             check: Callable[[object], str | None] | None = None, estimator=None, walker=None, servo=None) -> int:
    """Run ``plan`` on ``robot`` from its current (standing) state; fill ``buffer``; return the ticks run.

    ``check(state)`` may return a reason to stop (a fall, an e-stop): the loop raises :class:`PlanAborted`.
    ``on_tick(k)`` is called after each command (progress, log flushing). ``estimator``: a
    :func:`warm_estimator` pair (else one is built here). ``walker``: the :func:`warm_walker` of a plan with
    walk segments, which it runs on every state so that it is balanced when its segment starts. ``servo``: the
    payload's servo (``command_servo``/``read_servo``) for a plan that sweeps it, commanded and logged at 100 Hz."""
    kin, est = estimator if estimator is not None else (LegKinematics(), KalmanEstimator(dt=robot.dt))
    if plan.walks and walker is None:
        raise ValueError(f"run_plan: plan {plan.name} walks: give it a walker (warm_walker)")
    if plan.sweeps_servo and servo is None:
        raise ValueError(f"run_plan: plan {plan.name} sweeps the payload servo: give it the servo")
    plan.command(0.0)  # the plan's own first evaluation, outside the timed loop
    read_many = getattr(robot, "read_states", None)
    now = getattr(robot, "now", None)
    t0 = robot.read_state().time
    last = -np.inf
    ticks = int(round(plan.duration_s / robot.dt))
    k = 0
    while k < ticks:
        states = read_many() if read_many is not None else [robot.read_state()]
        states = [s for s in states if s.time > last]  # a robot without news repeats its newest state
        for state in states:
            last = state.time
            legs = kin.compute(state.q, state.dq)
            e = est.update(state, legs)
            buffer.state(state)
            buffer.estimate(state.time, e)
            if check is not None and (why := check(state)) is not None:
                raise PlanAborted(why)
        cmd = plan.command(last - t0)
        if walker is not None:
            walked = walker.update(state)
            velocity = plan.velocity(last - t0)
            if velocity is not None:
                walker.set_command(*velocity)
                cmd = walked
        robot.write_command(cmd)
        buffer.command(now() if now is not None else last, cmd)
        if servo is not None and plan.sweeps_servo and k % SERVO_EVERY_TICKS == 0:
            servo.command_servo(plan.servo_angle(last - t0))
            reading = servo.read_servo()
            buffer.servo(reading.stamp if reading.stamp is not None else last, reading.angle, reading.target)
        robot.step()
        k += 1
        if on_tick is not None:
            on_tick(k)
    return k


def collect_in_process(cfg, plan: ExcitationPlan, settle_s: float = SETTLE_S) -> RobotLog:
    """Run ``plan`` on the simulated Go2 of ``cfg`` (``robot.*`` may carry a reality) in this process.

    The robot first settles for ``settle_s`` under the stand hold, as ``t2e sysid collect`` waits for a still
    robot; the log starts with the plan."""
    from talk2escape.sim.robot import SimGo2

    robot = SimGo2(cfg)
    _hold(robot, settle_s)
    buffer = LowLevelBuffer()
    run_plan(robot, plan, buffer=buffer, walker=warm_walker(cfg, robot, plan), servo=robot)
    topics = buffer.take()
    return robot_log_from_topics(topics, meta=plan.meta())


def _ramp_to(robot, q_goal: np.ndarray, seconds: float, kp: float, kd: float) -> None:
    """Move the joint targets from where the joints are to ``q_goal`` over ``seconds`` (Unitree's stand-up
    recipe: a PD hold whose target slides), then hold for a moment."""
    from talk2escape.robot.interface import LowCmd

    q0 = np.asarray(robot.read_state().q, float).copy()
    ticks = max(1, int(seconds / robot.dt))
    for k in range(ticks + int(0.5 / robot.dt)):
        u = min(1.0, (k + 1) / ticks)
        u = u * u * (3.0 - 2.0 * u)  # smoothstep: no target jump at either end
        robot.read_state()
        robot.write_command(LowCmd(q=q0 + u * (q_goal - q0), kp=np.full(12, kp), kd=np.full(12, kd)))
        robot.step()


def _hold(robot, seconds: float) -> None:
    from talk2escape.robot import go2
    from talk2escape.robot.interface import LowCmd

    hold = LowCmd.hold(go2.STAND_Q.copy())
    for _ in range(int(seconds / robot.dt)):
        robot.read_state()
        robot.write_command(hold)
        robot.step()


def preflight_motion(cfg, robot, payload=None) -> list:
    """The deployment's pre-flight checks that concern the legs (link rate, IMU, battery, motor temperatures,
    motors answering) and, for a plan that sweeps the servo, the payload; raises ``PreflightError`` naming the
    first failure."""
    from talk2escape.mission.deploy import preflight

    return preflight(cfg, robot, payload=payload, client=None)


def collect_over_dds(cfg, network: str, domain_id: int, plan: ExcitationPlan, run_dir, progress=None,
                     on_tick: Callable[[int], None] | None = None) -> dict:
    """``t2e sysid collect``: pre-flight, release the sport service, stand up, run ``plan``, lie down, damp.

    The run folder gets ``log.mcap`` (the low-level topics of ``mission/lowlevel_log.py``),
    ``lowlevel_meta.json`` (the plan), ``config.yaml`` and ``collect.json`` (how it went). Any watchdog trip
    (stale link, tilt, joint limits; see ``robot/unitree.py``), a plan bound or Ctrl-C damps the motors; the
    log keeps what ran."""
    import json
    import signal
    from pathlib import Path

    from talk2escape.mission.recorder import McapLog
    from talk2escape.robot import go2
    from talk2escape.mission.deploy import PreflightError
    from talk2escape.robot.unitree import RobotConnectionError, SafetyStop, UnitreeGo2
    from talk2escape.robot.unitree_dds import leave_realtime, make_realtime

    say = progress or (lambda msg: None)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg.save(run_dir)
    (run_dir / "lowlevel_meta.json").write_text(json.dumps(plan.meta(), indent=1))
    robot = UnitreeGo2(cfg, network, domain_id, lowlevel=True)
    payload = None
    if plan.sweeps_servo:  # the servo is on the payload's own link
        from talk2escape.robot.payload_dds import PayloadClient

        payload = PayloadClient(timeout_s=cfg.deploy.payload_timeout_s)
    mcap = McapLog(run_dir / "log.mcap")
    buffer = LowLevelBuffer()
    outcome = {"plan": plan.name, "planned_s": plan.duration_s, "ticks": 0, "stopped": None}
    interrupted = []

    def on_signal(signum, frame):
        interrupted.append(signum)
        robot.trip(f"interrupted ({signal.Signals(signum).name}): damping")

    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}

    def flush() -> None:
        for topic, batch in buffer.take().items():
            mcap.lowlevel(topic, batch)

    def tick(k: int) -> None:
        if k % 50 == 0:
            flush()
        if on_tick is not None:
            on_tick(k)

    def check(state) -> str | None:
        return robot.tripped

    try:
        try:
            robot.wait_for_state(timeout=2.0)
        except RobotConnectionError as exc:
            raise PreflightError(f"pre-flight: rt/lowstate: {exc}") from None
        estimator = warm_estimator(robot)
        walker = warm_walker(cfg, robot, plan)
        checks = preflight_motion(cfg, robot, payload)
        for c in checks:
            say(f"pre-flight {c.name}: ok ({c.detail})")
        outcome["preflight"] = [c.__dict__ for c in checks]
        robot.release_sport_service()
        # a 500 Hz loop like the deployment's controller: its threads (the loop, the watchdog, CycloneDDS'
        # receivers) under SCHED_FIFO, and the GIL handed over within 0.5 ms; at normal priority on a loaded
        # two-core machine the loop stalled for 50-75 ms every few seconds and the watchdog damped the plan
        sys.setswitchinterval(0.0005)
        note = make_realtime(cfg.deploy.realtime_priority)
        if note:
            say(note)
        robot.arm()
        say("sport service released: standing up")
        _ramp_to(robot, np.asarray(go2.STAND_Q, float), 2.0, 40.0, 1.0)
        _hold(robot, SETTLE_S)  # a still robot before the plan: its stand segment reads the gyro's bias
        say(f"running plan {plan.name} ({plan.duration_s:.0f} s)")
        try:
            outcome["ticks"] = run_plan(robot, plan, buffer=buffer, on_tick=tick, check=check, estimator=estimator,
                                        walker=walker, servo=payload)
        except PlanAborted as exc:
            outcome["stopped"] = str(exc)
        if robot.tripped is None:
            say("plan done: lying down")
            _ramp_to(robot, np.asarray(go2.LIE_Q, float), 2.0, 40.0, 1.0)
            robot.trip("collection finished: damping")
    except SafetyStop as exc:
        outcome["stopped"] = exc.cause if hasattr(exc, "cause") else str(exc)
    finally:
        leave_realtime()
        flush()
        mcap.close()
        for sig, h in old.items():
            signal.signal(sig, h)
        if payload is not None:
            payload.close()
        robot.close()
    outcome["interrupted"] = bool(interrupted)
    if outcome["stopped"] is None and robot.tripped not in (None, "collection finished: damping"):
        outcome["stopped"] = robot.tripped
    (run_dir / "collect.json").write_text(json.dumps(outcome, indent=1, default=str))
    return outcome


__all__ = ["collect_over_dds", "preflight_motion", "run_plan", "collect_in_process", "PlanAborted", "TOPIC_STATE",
           "TOPIC_CMD", "TOPIC_ESTIMATE"]
