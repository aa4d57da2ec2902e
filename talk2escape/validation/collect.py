"""Drive an excitation plan on a robot and log what the deploy side sees.

:func:`run_plan` is the loop ``t2e sysid collect`` runs in its controller process, over any
:class:`~talk2escape.robot.interface.Robot`: the Unitree Go2 over DDS (the bridge or the real robot) or, for
tests and quick studies, the simulated Go2 in this process (:func:`collect_in_process`). Every tick it reads
the state(s), updates the onboard estimator, sends ``plan.command(t)`` and logs both; the result is a
:class:`~talk2escape.validation.log.RobotLog` that holds only what a robot's own log can hold.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from talk2escape.control.estimation import KalmanEstimator
from talk2escape.control.kinematics import LegKinematics
from talk2escape.mission.lowlevel_log import TOPIC_CMD, TOPIC_ESTIMATE, TOPIC_STATE, LowLevelBuffer
from talk2escape.validation.excitation import ExcitationPlan
from talk2escape.validation.log import RobotLog, robot_log_from_topics


class PlanAborted(RuntimeError):
    """The plan stopped early (a trip, a fall, the operator); the log holds what ran."""


def run_plan(robot, plan: ExcitationPlan, *, buffer: LowLevelBuffer, on_tick: Callable[[int], None] | None = None,
             check: Callable[[object], str | None] | None = None) -> int:
    """Run ``plan`` on ``robot`` from its current (standing) state; fill ``buffer``; return the ticks run.

    ``check(state)`` may return a reason to stop (a fall, an e-stop): the loop raises :class:`PlanAborted`.
    ``on_tick(k)`` is called after each command (progress, log flushing)."""
    kin = LegKinematics()
    est = KalmanEstimator(dt=robot.dt)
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
        robot.write_command(cmd)
        buffer.command(now() if now is not None else last, cmd)
        robot.step()
        k += 1
        if on_tick is not None:
            on_tick(k)
    return k


def collect_in_process(cfg, plan: ExcitationPlan, settle_s: float = 1.0) -> RobotLog:
    """Run ``plan`` on the simulated Go2 of ``cfg`` (``robot.*`` may carry a reality) in this process.

    The robot first settles for ``settle_s`` under the stand hold, as ``t2e sysid collect`` waits for a still
    robot; the log starts with the plan."""
    from talk2escape.robot.interface import LowCmd
    from talk2escape.robot import go2
    from talk2escape.sim.robot import SimGo2

    robot = SimGo2(cfg)
    hold = LowCmd.hold(go2.STAND_Q.copy())
    for _ in range(int(settle_s / robot.dt)):
        robot.write_command(hold)
        robot.step()
    buffer = LowLevelBuffer()
    run_plan(robot, plan, buffer=buffer)
    topics = buffer.take()
    return robot_log_from_topics(topics, meta=plan.meta())


__all__ = ["run_plan", "collect_in_process", "PlanAborted", "TOPIC_STATE", "TOPIC_CMD", "TOPIC_ESTIMATE"]
