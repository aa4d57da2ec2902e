"""Point-to-point tracker: a target (x, y[, yaw]) in the odometry frame -> body velocity commands.

Two layers, as on the robot's native navigation stack:

* a receding-horizon controller (CasADi + IPOPT, built once, warm-started) over a holonomic
  base model in the odometry frame, with body-frame velocity and acceleration limits, replanned
  at ``rate_hz`` (10-20 Hz);
* ruckig, which turns the planner's first command into a jerk-limited velocity profile that the
  500 Hz locomotion loop follows, so commands never step.

A new target may arrive at any moment (the MLLM loop replaces waypoints asynchronously): it
preempts the old one at the next tick. A depth-based safety stop zeroes forward motion when
points from the forward camera lie closer than ``stop_distance`` along the direction of motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import casadi as ca
import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Ruckig

from talk2escape.config import TrackerConfig


class TrackerStatus(str, Enum):
    IDLE = "idle"  # no target
    ACTIVE = "active"  # moving toward the target
    ARRIVED = "arrived"  # within tolerance; commands are zero
    BLOCKED = "blocked"  # safety stop: obstacle ahead in the direction of motion
    STALLED = "stalled"  # walking without getting anywhere (see TrackerConfig.stall_s); commands are zero


def wrap(a: float) -> float:
    return math.remainder(a, math.tau)


@dataclass
class Target:
    x: float
    y: float
    yaw: float | None = None


class RecedingHorizonPlanner:
    """min sum ||p_k - p*||^2_Q + heading + ||u_k||^2_R + ||u_k - u_{k-1}||^2_S over a holonomic model.

    State (x, y, yaw) in the odometry frame; input (vx, vy, wz) in the body frame.
    """

    def __init__(self, cfg: TrackerConfig):
        self.cfg = cfg
        N, dt = cfg.horizon, cfg.horizon_dt
        opti = ca.Opti()
        X = opti.variable(3, N + 1)
        U = opti.variable(3, N)
        x0 = opti.parameter(3)
        goal = opti.parameter(2)
        yaw_ref = opti.parameter()
        w_yaw = opti.parameter()
        u_prev = opti.parameter(3)
        opti.subject_to(X[:, 0] == x0)
        cost = 0
        for k in range(N):
            c, s = ca.cos(X[2, k]), ca.sin(X[2, k])
            vx, vy, wz = U[0, k], U[1, k], U[2, k]
            opti.subject_to(X[0, k + 1] == X[0, k] + dt * (c * vx - s * vy))
            opti.subject_to(X[1, k + 1] == X[1, k] + dt * (s * vx + c * vy))
            opti.subject_to(X[2, k + 1] == X[2, k] + dt * wz)
            du = U[:, k] - (u_prev if k == 0 else U[:, k - 1])
            opti.subject_to(opti.bounded(-cfg.max_accel * dt, du[0], cfg.max_accel * dt))
            opti.subject_to(opti.bounded(-cfg.max_accel * dt, du[1], cfg.max_accel * dt))
            opti.subject_to(opti.bounded(-cfg.max_yaw_accel * dt, du[2], cfg.max_yaw_accel * dt))
            e = X[0:2, k + 1] - goal
            cost += cfg.w_pos * ca.sumsqr(e)
            cost += w_yaw * (1 - ca.cos(X[2, k + 1] - yaw_ref))
            cost += cfg.w_u * (vx**2 + cfg.lateral_penalty * vy**2 + 0.1 * wz**2)
            cost += cfg.w_du * ca.sumsqr(du)
        cost += cfg.w_terminal * ca.sumsqr(X[0:2, N] - goal)
        opti.subject_to(opti.bounded(cfg.min_vx, U[0, :], cfg.max_vx))
        opti.subject_to(opti.bounded(-cfg.max_vy, U[1, :], cfg.max_vy))
        opti.subject_to(opti.bounded(-cfg.max_wz, U[2, :], cfg.max_wz))
        opti.minimize(cost)
        # expand: the NLP's functions as SX expression graphs, not MX calls: a fifth of the solve time
        # here went to evaluating them through the MX virtual machine (same iterates either way)
        opti.solver("ipopt", {"print_time": False, "expand": True, "ipopt.print_level": 0, "ipopt.sb": "yes",
                              "ipopt.max_iter": 60, "ipopt.tol": 1e-4, "ipopt.acceptable_tol": 1e-3,
                              "ipopt.warm_start_init_point": "yes"})
        self._opti, self._X, self._U = opti, X, U
        # set up once, then arrays in and out: one Function call per plan, without Opti's per-call
        # Python work (set_value, set_initial, solve: a third of a plan's time); the same IPOPT from
        # the same initial point, so the same iterates
        self._params = dict(x0=x0, goal=goal, yaw_ref=yaw_ref, w_yaw=w_yaw, u_prev=u_prev)
        self._plan = opti.to_function("tracker_plan", [x0, goal, yaw_ref, w_yaw, u_prev, X, U], [X, U])
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._u_guess = np.zeros((3, cfg.horizon))
        self.failures = 0

    def solve(self, pose: np.ndarray, goal: np.ndarray, yaw_ref: float, w_yaw: float,
              u_prev: np.ndarray) -> np.ndarray:
        N = self.cfg.horizon
        if self._last is not None:
            Xg, Ug = self._last
            Xg = Xg.copy()
            Xg[:, 0] = pose
            self._u_guess = Ug
        else:  # a fresh start: the state at the pose; the inputs as last guessed (as Opti keeps them)
            Xg, Ug = np.tile(np.reshape(pose, (3, 1)), (1, N + 1)), self._u_guess
        Xs, Us = self._plan(pose, goal, pose[2] + wrap(yaw_ref - pose[2]), w_yaw, u_prev, Xg, Ug)  # nearest
        # branch of the yaw angle; not converged in max_iter: the best iterate, feasible-ish
        self.failures += not self._plan.stats()["success"]
        Xs, Us = np.array(Xs), np.array(Us).reshape(3, -1)
        # shift for the next warm start
        self._last = (np.hstack([Xs[:, 1:], Xs[:, -1:]]), np.hstack([Us[:, 1:], Us[:, -1:]]))
        return Us[:, 0]

    def reset(self) -> None:
        self._last = None


MAX_SMOOTH_STEPS = 25  # control periods one late tick may catch up on (0.25 s at 100 Hz)


class PointToPointTracker:
    """Few verbs: ``set_target``, ``cancel``, ``update_obstacles``, then ``step`` every control tick."""

    def __init__(self, cfg: TrackerConfig | None = None, control_dt: float = 0.002):
        self.cfg = cfg or TrackerConfig()
        self.control_dt = control_dt
        self.planner = RecedingHorizonPlanner(self.cfg)
        self._otg = Ruckig(3, control_dt)
        self._inp = InputParameter(3)
        self._out = OutputParameter(3)
        self._inp.control_interface = ControlInterface.Velocity
        self._inp.max_velocity = [self.cfg.max_vx, self.cfg.max_vy, self.cfg.max_wz]
        self._inp.max_acceleration = [self.cfg.max_accel, self.cfg.max_accel, self.cfg.max_yaw_accel]
        self._inp.max_jerk = [self.cfg.max_jerk, self.cfg.max_jerk, self.cfg.max_yaw_jerk]
        self._inp.current_position = [0.0, 0.0, 0.0]
        self._inp.current_velocity = [0.0, 0.0, 0.0]
        self._inp.current_acceleration = [0.0, 0.0, 0.0]
        self._inp.target_velocity = [0.0, 0.0, 0.0]
        self.target: Target | None = None
        self.status = TrackerStatus.IDLE
        self._next_plan_t = -math.inf
        self._plan_cmd = np.zeros(3)
        self._obstacle_dist = math.inf
        self.target_bearing = 0.0  # rad, the target's direction off the nose at the last step (left positive)
        self.replans = 0
        self.safety_stops = 0
        self.slippery = False  # the locomotion controller reports slipping feet: slow down on this stretch
        self.slippery_ticks = 0
        self.plan_ms: list[float] = []
        self._t_smooth: float | None = None  # time of the last velocity-smoothing step
        self._progress_from: tuple[float, float, float, float] | None = None
        self._backoff_until: float | None = None  # a stalled walk backs off until then
        self.stalls = 0

    # ---- verbs -------------------------------------------------------------------------------
    def set_target(self, x: float, y: float, yaw: float | None = None) -> None:
        """Go to (x, y[, yaw]) in the odometry frame, preempting any current target."""
        self.target = Target(float(x), float(y), None if yaw is None else float(yaw))
        self.status = TrackerStatus.ACTIVE
        self._backoff_until = None
        self._next_plan_t = -math.inf  # replan at the very next tick
        self._progress_from = None  # (t, x, y, yaw) where the walk last made progress

    def cancel(self) -> None:
        """Stop where you are (the robot pauses: dialogue, MLLM hold)."""
        self.target = None
        self.status = TrackerStatus.IDLE
        self._backoff_until = None
        self.planner.reset()

    def update_obstacles(self, points_body: np.ndarray | None) -> None:
        """Body-frame points (N, 3) from the forward depth view; None clears them."""
        if points_body is None or len(points_body) == 0:
            self._obstacle_dist = math.inf
            return
        p = np.asarray(points_body, float)
        c = self.cfg
        in_height = (p[:, 2] > c.obstacle_min_height) & (p[:, 2] < c.obstacle_max_height)
        ahead = p[in_height & (p[:, 0] > c.body_front) & (np.abs(p[:, 1]) < c.safety_half_width)]
        self._obstacle_dist = float(ahead[:, 0].min() - c.body_front) if len(ahead) else math.inf

    def set_slippery(self, slipping: bool) -> None:
        """Told every tick by the stack (``LocomotionController.slipping``): scale the speeds down while set."""
        self.slippery = bool(slipping)

    @property
    def backing_off(self) -> bool:
        """A stalled walk still backing off (the step is not over until it has)."""
        return self._backoff_until is not None

    @property
    def turning_to_target(self) -> bool:
        """Blocked while the target is still well off the nose: the safety stop holds the robot's forward motion
        while it turns to face the way it goes, which is no sign that the way is shut."""
        return self.target is not None and abs(self.target_bearing) > math.radians(self.cfg.blocked_facing_deg)

    @property
    def obstacle_distance(self) -> float:
        """Free distance ahead of the body's front, m."""
        return self._obstacle_dist

    def step(self, pose: np.ndarray, t: float) -> np.ndarray:
        """Pose (x, y, yaw) in the odometry frame at time t -> (vx, vy, wz) body command."""
        pose = np.asarray(pose, float)
        if self.target is not None:
            self.target_bearing = wrap(math.atan2(self.target.y - pose[1], self.target.x - pose[0]) - pose[2])
            if self._stalled(pose, t):
                self.stalls += 1
                self.status = TrackerStatus.STALLED
                self.target = None
                self.planner.reset()
                # backing straight off frees a body caught by its shoulder or its back, where turning would not;
                # the smoothed command starts from rest, as the stuck robot is (not from the speed it pushed with)
                self._inp.current_velocity = [0.0, 0.0, 0.0]
                self._inp.current_acceleration = [0.0, 0.0, 0.0]
                self._backoff_until = t + self.cfg.stall_backoff_m / (0.75 * abs(self.cfg.min_vx) or 1.0)
        if self._backoff_until is not None:
            if t < self._backoff_until:
                return self._smooth(np.array([0.75 * self.cfg.min_vx, 0.0, 0.0]), t)
            self._backoff_until = None
        desired = np.array(self._desired(pose, t), float)
        forward = desired[0] > 0
        if forward and math.isfinite(self._obstacle_dist):
            # brake in time: no faster forward than stops within the free distance left before the stop
            # distance, at half the deceleration limit (ruckig's jerk limit and the camera's frame rate take
            # the rest); without it the robot walked into the wall at full speed and stood pressed against it
            room = max(0.0, self._obstacle_dist - self.cfg.stop_distance)
            desired[0] = min(desired[0], math.sqrt(self.cfg.max_accel * room))
        if forward and self._obstacle_dist < self.cfg.stop_distance:
            if self.status != TrackerStatus.BLOCKED:
                self.safety_stops += 1
            self.status = TrackerStatus.BLOCKED
            wz = desired[2]
            if self.target is not None and math.hypot(self.target.x - pose[0], self.target.y - pose[1]) > self.cfg.face_target_beyond:
                # held: turn to face the target (the plan's own turn leans on sideways motion, which the stop
                # also holds, and stalls some 25 degrees off); once facing it and still held, the way is shut
                turn = float(np.clip(self.cfg.blocked_turn_gain * self.target_bearing, -self.cfg.max_wz, self.cfg.max_wz))
                wz = turn if abs(turn) > abs(wz) or wz * turn < 0 else wz
            desired = np.array([0.0, 0.0, wz])
        elif self.status == TrackerStatus.BLOCKED:
            self.status = TrackerStatus.ACTIVE
        if self.slippery:
            self.slippery_ticks += 1
            desired = desired * self.cfg.slip_speed_scale
        return self._smooth(desired, t)

    # ---- internals -----------------------------------------------------------------------------
    def _stalled(self, pose: np.ndarray, t: float) -> bool:
        """No progress (travel or turning) for ``stall_s`` while walking. The safety stop's own hold is no stall
        (it ends the step by itself), nor is settling onto the target (within a corner's radius of it)."""
        c, mark = self.cfg, self._progress_from
        near = math.hypot(self.target.x - pose[0], self.target.y - pose[1]) < c.corner_radius
        if (mark is None or near or self.status == TrackerStatus.BLOCKED
                or math.hypot(pose[0] - mark[1], pose[1] - mark[2]) > c.stall_move_m
                or abs(wrap(pose[2] - mark[3])) > c.stall_turn_rad):
            self._progress_from = (t, float(pose[0]), float(pose[1]), float(pose[2]))
            return False
        return t - mark[0] > c.stall_s

    def _desired(self, pose: np.ndarray, t: float) -> np.ndarray:
        tgt = self.target
        if tgt is None:
            return np.zeros(3)
        dx, dy = tgt.x - pose[0], tgt.y - pose[1]
        dist = math.hypot(dx, dy)
        yaw_ok = tgt.yaw is None or abs(wrap(tgt.yaw - pose[2])) < self.cfg.yaw_tolerance
        # arrived only once there *and* nearly still: passing through the tolerance at speed would
        # coast past the goal while the jerk-limited profile brakes
        slow = float(np.linalg.norm(self._inp.current_velocity[:2])) < self.cfg.arrive_speed
        if dist < self.cfg.goal_tolerance and yaw_ok and slow:
            self.status = TrackerStatus.ARRIVED
            self.target = None
            self.planner.reset()
            return np.zeros(3)
        if t >= self._next_plan_t:
            import time

            # far away: face the target (Go2 walks best forward); close: the requested yaw, if any
            if dist > self.cfg.face_target_beyond or tgt.yaw is None:
                yaw_ref = math.atan2(dy, dx) if dist > 0.05 else pose[2]
                w_yaw = self.cfg.w_heading * min(1.0, dist / self.cfg.face_target_beyond)
            else:
                yaw_ref, w_yaw = tgt.yaw, self.cfg.w_heading
            t0 = time.perf_counter()
            self._plan_cmd = self.planner.solve(pose, np.array([tgt.x, tgt.y]), yaw_ref, w_yaw,
                                                np.array(self._inp.current_velocity))
            self.plan_ms.append(1e3 * (time.perf_counter() - t0))
            self.replans += 1
            self._next_plan_t = t + 1.0 / self.cfg.rate_hz
        return self._plan_cmd

    def _smooth(self, desired: np.ndarray, t: float) -> np.ndarray:
        # ruckig steps by control_dt; a loop that ran late (a deployment's navigation process on a busy
        # computer) steps it by the time that really passed, or the command would brake and turn in
        # slow motion and the robot orbit its waypoint. A longer gap (a camera sweep, a stall) is a
        # pause, not a ramp: one step, as on a loop that keeps time
        steps = 1
        if self._t_smooth is not None:
            late = round((t - self._t_smooth) / self.control_dt)
            steps = late if 1 < late <= MAX_SMOOTH_STEPS else 1
        self._t_smooth = t
        self._inp.target_velocity = [float(v) for v in desired]
        for _ in range(steps):
            self._otg.update(self._inp, self._out)
            self._out.pass_to_input(self._inp)
        return np.array(self._out.new_velocity)
