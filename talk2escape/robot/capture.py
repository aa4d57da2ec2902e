"""Four-view capture: sweep the servo to 0/90/180/270 deg, settle, grab a frame at each.

Works on any :class:`~talk2escape.robot.interface.Robot`: the sweep runs the robot's control loop
tick by tick (so it takes real or simulated time, as on the Go2), giving the caller's controller
every tick through ``on_tick`` so the legs stay under control while the camera turns.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from talk2escape.config import ServoConfig
from talk2escape.robot import go2
from talk2escape.robot.interface import LowCmd, LowState, Robot, View

HEADINGS_DEG = (0, 90, 180, 270)  # front, left, back, right (counter-clockwise)

PoseSource = Callable[[], np.ndarray] | np.ndarray
TickCallback = Callable[[LowState], LowCmd | None]


class ServoSweepTimeout(RuntimeError):
    pass


def _pose(src: PoseSource) -> np.ndarray:
    return np.asarray(src() if callable(src) else src, float)


def settle_servo(robot: Robot, angle: float, cfg: ServoConfig, on_tick: TickCallback | None = None) -> float:
    """Command the servo and run the control loop until it is still at ``angle``; return the time it took."""
    robot.command_servo(angle)
    t0 = robot.time
    while True:
        s = robot.read_servo()
        if abs(s.angle - angle) < cfg.settle_tolerance and abs(s.velocity) < cfg.settle_speed:
            return robot.time - t0
        # judged on the reading's own clock: a reading that arrives late (a busy machine, a slow
        # link) is late news of a moving servo, not a servo that failed to settle in time
        elapsed = (s.stamp if s.stamp is not None else robot.time) - t0
        if elapsed > cfg.settle_timeout:
            raise ServoSweepTimeout(
                f"servo did not settle at {math.degrees(angle):.0f} deg within {cfg.settle_timeout} s "
                f"(at {math.degrees(s.angle):.1f} deg, {s.velocity:.2f} rad/s)")
        if on_tick is not None:
            cmd = on_tick(robot.read_state())
            if cmd is not None:
                robot.write_command(cmd)
        robot.step()


FRAME_PERIOD = 1.0 / 30.0  # the D435 streams at 30 Hz: a lost frame costs one frame period


def run_ticks(robot: Robot, seconds: float, on_tick: TickCallback | None = None) -> None:
    """Run the control loop for ``seconds`` (at least one tick)."""
    for _ in range(max(1, round(seconds / robot.dt))):
        if on_tick is not None:
            cmd = on_tick(robot.read_state())
            if cmd is not None:
                robot.write_command(cmd)
        robot.step()


def grab_valid_frame(robot: Robot, on_tick: TickCallback | None = None, tries: int = 10,
                     at_angle: float | None = None, angle_tolerance: float = math.radians(3.0)):
    """Grab a frame, waiting for the next one while the driver drops them; with ``at_angle``, also while the
    frames were taken with the servo elsewhere (a camera streaming over the network at a few hertz hands out a
    frame taken before the servo reached its heading: that view would carry the wrong heading's label).

    A robot whose camera comes over the network says how long a frame may take
    (``robot.frame_timeout_s``, robot time); the simulator's camera gets ``tries`` frame periods."""
    budget = getattr(robot, "frame_timeout_s", None)
    t0 = robot.time
    n = stale = 0
    while True:
        frame = robot.grab_frame()
        if not frame.dropped:
            off = None if at_angle is None else abs(math.remainder(frame.servo_angle - at_angle, math.tau))
            if off is None or off <= angle_tolerance:
                return frame
            stale += 1
        n += 1
        if (budget is None and n >= tries) or (budget is not None and robot.time - t0 > budget):
            break
        run_ticks(robot, FRAME_PERIOD, on_tick)
    if stale:
        raise ServoSweepTimeout(f"no camera frame taken at {math.degrees(at_angle):.0f} deg within "
                                f"{budget if budget is not None else n * FRAME_PERIOD:g} s ({stale} taken elsewhere)")
    raise ServoSweepTimeout(f"camera dropped {n} frames in a row" if budget is None else
                            f"no camera frame within {budget:g} s ({n} tries)")


def capture_views(
    robot: Robot,
    cfg: ServoConfig,
    odom_T_base: PoseSource,
    on_tick: TickCallback | None = None,
    headings_deg: Sequence[int] = HEADINGS_DEG,
    return_to_front: bool = True,
) -> list[View]:
    """Sweep and return one :class:`View` per heading, each posed in the odometry frame.

    ``odom_T_base`` is the pose estimate (a 4x4 matrix, or a callable giving the current one, as the
    robot may drift during the sweep). The camera pose uses the *measured* servo angle.
    """
    views = []
    for heading in headings_deg:
        settle_servo(robot, math.radians(heading), cfg, on_tick)
        frame = grab_valid_frame(robot, on_tick, at_angle=math.radians(heading),
                                 angle_tolerance=max(3.0 * cfg.settle_tolerance, math.radians(2.0)))
        T_base = _pose(odom_T_base)
        views.append(View(heading_deg=int(heading), frame=frame,
                          pose_odom=T_base @ go2.base_T_camera(frame.servo_angle), base_pose_odom=T_base))
    if return_to_front:
        settle_servo(robot, 0.0, cfg, on_tick)
    return views
