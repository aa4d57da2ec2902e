"""The Talk2Escape loop, once, for the simulator and for the real Go2.

Each reasoning step is the paper's method::

    capture four views  ->  monitor  ->  (fires) translate, ask the hint source, record the exchange
    ->  navigation prompt with the Navigation Assistance block  ->  MLLM (re-ask, fallback)
    ->  waypoint  ->  track it until arrived, blocked or timed out

:class:`Talk2EscapeLoop` knows a :class:`~talk2escape.navigation.stack.RobotStack` (around any
:class:`~talk2escape.robot.interface.Robot`), a pose source (the estimate in the map frame), a hint
source, an optional goal distance for the monitor, hooks and a recorder. It imports nothing from
``sim/`` and never sees a world: the wirings (``mission/episode.py`` for the simulator, the deploy
wiring for the robot) decide what the hooks know. Ground truth, where there is any, comes in only
as the optional ``truth`` pose callable (for logs, markers and metrics-facing records).

Simulated or real time: with ``realtime=False`` (MuJoCo) simulated time stands still while a person
or a model thinks and their latency is paid in simulated time afterwards, so a run replays exactly.
With ``realtime=True`` (the robot's ``step()`` waits for the wall clock) every blocking call -- the
MLLM, the human poll, the human's answer -- runs beside the control loop, which keeps ticking.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.navigation.assistance import DialogueHistory
from talk2escape.dialogue.hints import HintSource
from talk2escape.dialogue.translator import (REASK_QUESTION, TRANSLATOR_SYSTEM, TranslatorResult, make_translator,
                                             offline_question, parse_question, slot_of, translator_situation)
from talk2escape.dialogue.triggers import (DialogueMonitor, HumanPoll, TriggerDecision, deviation_means, make_trigger,
                                           repeat_count)
from talk2escape.navigation.mllm.ask import AskResult, LatencyModel, ask_validated
from talk2escape.navigation.mllm.factory import key_var
from talk2escape.navigation.mllm.keys import redact_obj
from talk2escape.navigation.mllm.prompt import ImageBlock, MllmClient, Prompt, TextBlock
from talk2escape.navigation.gta import GtaConfig, GtaMemory, build_gta_prompt
from talk2escape.navigation.mllm.schema import NavAnswer, parse_nav_answer
from talk2escape.navigation.prompts import build_nav_prompt, describe_action, format_topological_map
from talk2escape.navigation.stack import RobotStack
from talk2escape.navigation.waypoints import FreeSpace, TopologicalGraph, WaypointParams, waypoint_from_answer
from talk2escape.perception.prompt_views import view_for_prompt
from talk2escape.robot.capture import capture_views
from talk2escape.mission.map_frame import PoseSource, recorded_moves, repeat_move

SAMPLE_PERIOD = 0.1  # s between recorded trajectory samples
FALL_CHECK_TICKS = 10  # control ticks between fall checks (50 Hz: a fall takes far longer than 20 ms)
BLOCKED_GIVE_UP_S = 2.0  # s held by the safety stop, facing the target, before the step ends and the agent re-plans
BLOCKED_TURNING_GIVE_UP_S = 6.0  # likewise while still turning toward the target (turns take a second or two)
# a repeated move whose recorded start lies farther than this from the robot is walked from here, not along its path
REPLAN_OFF_M = 0.5
GOAL_TRIGGERS = ("deviation", "hybrid")  # the triggers that compare goal distances

GoalDistance = Callable[[np.ndarray], float]  # (x, y, yaw) in the map frame -> d_t, metres
PoseFn = Callable[[], np.ndarray]  # () -> (x, y, yaw) in the map frame
FallCheck = Callable[[], "dict | None"]  # () -> a description of the fall, or None while standing
TickHook = Callable[[float], None]  # (robot time) -> None; may raise LoopStop


class LoopStop(Exception):
    """Raised by a tick hook (the field watchdog, an e-stop) to end the episode at once.

    ``reason`` becomes the outcome's ``exit_reason`` (e.g. "stale rt/lowstate for 50 ms: damping").
    """

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class StopFlag:
    """A tick hook that ends the run at the next tick once :meth:`request` was called, from a signal
    handler (SIGINT/SIGTERM), an e-stop thread or a console: ``tick_hooks=[flag]``."""

    def __init__(self) -> None:
        self.reason: str | None = None

    def request(self, reason: str) -> None:
        if self.reason is None:  # the first cause is the one reported
            self.reason = reason

    def __call__(self, t: float) -> None:
        if self.reason is not None:
            raise LoopStop(self.reason)


class LoopObserver:
    """Watches the loop from its own thread (the web console): each call must return at once.

    The loop calls these at its stages, in order; ``sampled`` at every trajectory sample
    (``SAMPLE_PERIOD`` of robot time). They see what the loop is about to record, nothing more.
    """

    def step_started(self, loop: "Talk2EscapeLoop", step: int) -> None: ...

    def views_captured(self, loop: "Talk2EscapeLoop", step: int, views) -> None: ...

    def monitor_checked(self, loop: "Talk2EscapeLoop", step: int, decision: TriggerDecision) -> None: ...

    def step_recorded(self, loop: "Talk2EscapeLoop", record: dict) -> None: ...

    def sampled(self, loop: "Talk2EscapeLoop", t: float) -> None: ...


class GoalRequired(ValueError):
    """A trigger or oracle that needs the goal, in a run that has none (the field without --goal)."""


def euclidean_goal_distance(goal: Sequence[float]) -> GoalDistance:
    """d_t of the paper: the planar Euclidean distance to ``goal`` (x, y in the map frame)."""
    g = np.asarray(goal, float)[:2]
    return lambda pose: float(np.linalg.norm(np.asarray(pose, float)[:2] - g))


@dataclass
class StepLog:
    step: int
    time: float
    pose_est_world: list[float]  # the estimate in the map frame
    pose_gt_world: list[float] | None  # ground truth in the map frame; None without any (the field)
    trigger: dict
    exchange: dict | None
    answer: dict | None
    waypoint: dict | None
    outcome: str


@dataclass
class LoopOutcome:
    steps: list[StepLog]
    stop_called: bool
    exit_reason: str  # "stop_called", "max_steps", "fell", "wall_timeout", "aborted_mllm", or a LoopStop's reason / stop_on message
    stopped_by: BaseException | None = None  # the LoopStop (or ``stop_on`` exception) that ended the run
    fell: bool = False
    fall_info: dict | None = None
    estimate: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # t, x, y, yaw (map frame)
    truth: np.ndarray | None = None  # t, x, y, yaw of ground truth, where there is any
    waypoints: list[list[float]] = field(default_factory=list)  # map frame
    trigger_points: list[list[float]] = field(default_factory=list)  # map frame
    mllm_calls: int = 0  # navigation calls (attempts)
    translator_calls: int = 0  # the MLLM translator's calls (attempts), when dialogue.translator is mllm
    fallbacks: int = 0
    mllm_latency: list[float] = field(default_factory=list)
    interventions: int = 0
    time_s: float = 0.0  # robot time at the end
    wall_s: float = 0.0


class Talk2EscapeLoop:
    """One Talk2Escape episode on any robot: :meth:`run` is the paper's loop, one method per stage.

    Parameters beyond the obvious: ``goal_distance`` feeds the monitor (None: no goal is known, and
    the deviation/hybrid triggers are refused here, before anything moves); ``human_poll`` answers
    the human trigger's per-step "Intervene?" poll; ``truth`` is the true pose where one exists;
    ``fall_check`` is asked every ``FALL_CHECK_TICKS`` ticks; ``tick_hooks`` run every tick and may raise :class:`LoopStop`;
    exceptions of the types in ``stop_on`` (raised by the robot, say) end the run the same way;
    ``step_status`` adds text to the progress line; ``observer`` (a :class:`LoopObserver`) watches the
    stages; ``halt`` is asked every tick of a walk: True ends the walk at once (a supervisor's Halt),
    the robot holds and the next decision point asks the human trigger's poll, which then fires.
    """

    def __init__(self, cfg: RunConfig, stack: RobotStack, instruction: str, pose: PoseSource,
                 hints: HintSource, client: MllmClient, recorder, *,
                 goal_distance: GoalDistance | None = None,
                 human_poll: HumanPoll | None = None,
                 truth: PoseFn | None = None,
                 fall_check: FallCheck | None = None,
                 tick_hooks: Sequence[TickHook] = (),
                 stop_on: tuple[type[BaseException], ...] = (),
                 realtime: bool = False,
                 title: str | None = None,
                 progress: Callable[[str], None] | None = None,
                 step_status: Callable[[], str] | None = None,
                 observer: LoopObserver | None = None,
                 halt: Callable[[], bool] | None = None):
        dia = cfg.dialogue
        if dia.trigger in GOAL_TRIGGERS and goal_distance is None:
            raise GoalRequired(
                f"the {dia.trigger} trigger compares distances to the goal, and this run has no goal: "
                "give the goal (--goal X,Y, metres from where the robot stands) or choose the repeat, "
                "human, periodic or none trigger")
        if dia.pose_source == "ground_truth" and truth is None:
            raise ValueError("dialogue.pose_source=ground_truth needs ground truth, which this run does not have "
                             "(use dialogue.pose_source=fused)")
        self.cfg = cfg
        self.stack = stack
        self.robot = stack.robot
        self.instruction = instruction
        self.title = title or instruction
        self.pose = pose
        self.hints = hints
        self.client = client
        self.recorder = recorder
        self.goal_distance = goal_distance
        self.truth = truth
        self.fall_check = fall_check
        self.tick_hooks = list(tick_hooks)
        # exceptions that end the episode like a LoopStop (the driver's own safety stop, say), so
        # the outcome and the run folder survive them; the message becomes the exit reason
        self.stop_on = tuple(stop_on)
        self.realtime = realtime
        self.progress = progress or (lambda msg: None)
        self.step_status = step_status
        self.observer = observer or LoopObserver()
        self.halt = halt
        self._view_angles: list[dict] | None = None  # the last sweep's headings and servo angles
        self._replayed_moves = (deque(recorded_moves(Path(cfg.navigation.replay_moves_from)))
                                if cfg.navigation.replay_moves_from else None)
        self._moves_origin: tuple | None = None
        self.latency = LatencyModel.from_config(cfg.mllm.latency, seed=cfg.seed)
        self.monitor = DialogueMonitor(make_trigger(cfg, human_poll=human_poll), since_question=dia.windows_since_question)
        # the MLLM translator asks this loop's client (cache, replay, re-asks, latency: see translate)
        self.translator = make_translator(cfg) if dia.translator != "mllm" else None
        self.dialogue = DialogueHistory()
        self.topo = TopologicalGraph(cfg.navigation.topo_merge_m)
        self.wp_params = WaypointParams(max_step=cfg.navigation.max_step_m)
        # the GTA-style agent's volumetric map and graph (the other agents see only their views and history)
        self.gta = GtaMemory(GtaConfig(max_step_m=cfg.navigation.max_step_m)) if cfg.navigation.agent == "gta" else None
        self._gta_target = None  # the map-validated target of the step's answer
        self.history: list[str] = []
        self.est_track: list[list[float]] = []
        self.truth_track: list[list[float]] = []
        self._next_sample = 0.0
        self._blocked_ticks = 0
        self._blocked_ticks_in_step = 0  # all blocked ticks of the step, turning or not
        self.fell = False
        self.fall_info: dict | None = None
        self.fallbacks = 0
        self.mllm_calls = 0
        self.translator_calls = 0
        self.mllm_latency: list[float] = []
        self.waypoints: list[list[float]] = []
        self.trigger_points: list[list[float]] = []
        self.aborted = False  # the MLLM stopped answering: N failed requests in a row
        self._failed_requests = 0
        self._ticks = 0

    # ---- the episode --------------------------------------------------------------------------
    def run(self) -> LoopOutcome:
        nav = self.cfg.navigation
        wall0 = time.monotonic()
        steps: list[StepLog] = []
        stop_called, stopped_by, exit_reason = False, None, "max_steps"
        self.recorder.start(self.title)
        try:
            self._tick()
            self.pose.pose()  # fix the map frame once, at the start
            self._run_for(nav.settle_s)
            for step in range(nav.max_steps):
                if self.fell:
                    exit_reason = "fell"
                    break
                if time.monotonic() - wall0 > nav.max_wall_s:
                    exit_reason = "wall_timeout"
                    break
                log = self.reasoning_step(step)
                steps.append(log)
                if self.aborted:
                    exit_reason = "aborted_mllm"
                    break
                if log.outcome == "stop":
                    stop_called, exit_reason = True, "stop_called"
                    break
                if self.fell:
                    exit_reason = "fell"
                    break
        except (LoopStop, *self.stop_on) as stop:
            stopped_by, exit_reason = stop, getattr(stop, "reason", None) or str(stop)
        return self._outcome(steps, stop_called, exit_reason, stopped_by, time.monotonic() - wall0)

    def reasoning_step(self, step: int) -> StepLog:
        """One step of the method; each stage is one of the methods below, in this order."""
        self._say_progress(step)
        self.observer.step_started(self, step)
        views = self.look_around(step)
        self.observer.views_captured(self, step, views)
        est = self.pose.pose()
        gt = self.truth() if self.truth is not None else None
        node = self.topo.visit(self.stack.pose2d[:2])
        if self.gta is not None:
            pose = self.stack.pose2d
            self._blocking(lambda: self.gta.observe(views, pose[:2], float(pose[2]), step))
        decision = self.check_monitor(gt if self.cfg.dialogue.pose_source == "ground_truth" else est)
        self.observer.monitor_checked(self, step, decision)
        exchange = self.consult(step, views, decision) if decision.fire else None
        prompt = self.build_prompt(step, views, node)
        result = self.ask_mllm(prompt, views)
        waypoint, outcome = self.act(views, result.answer)
        log = StepLog(step, self.robot.time, est.tolist(), gt.tolist() if gt is not None else None,
                      {"fire": decision.fire, "kind": decision.kind, "reason": decision.reason},
                      exchange, result.answer.model_dump() if result.answer is not None else None,
                      waypoint, outcome)
        self.record_step(prompt, result, log)
        return log

    # ---- 1. look around: the servo sweeps, the legs keep balancing -----------------------------
    def look_around(self, step: int) -> list:
        self.stack.hold()
        self.stack.sweeping = True
        try:
            views = capture_views(self.robot, self.cfg.servo, lambda: self.stack.odom_T_base,
                                  on_tick=self._sweep_tick)
        finally:
            self.stack.sweeping = False
        self.recorder.save_views(step, views)
        # the servo angle each view was taken at, beside its heading: what a field run's log shows of its camera
        self._view_angles = [{"heading_deg": v.heading_deg, "servo_deg": round(math.degrees(v.servo_angle), 2)}
                             for v in views]
        return views

    # ---- 2. the monitor and, if it fires, the dialogue -----------------------------------------
    def check_monitor(self, pose: np.ndarray) -> TriggerDecision:
        d = self.goal_distance(pose) if self.goal_distance is not None else None
        # the human trigger's poll waits for a person (in real time the legs keep balancing meanwhile)
        return self._blocking(lambda: self.monitor.observe(pose[:2], d))

    def consult(self, step: int, views, decision: TriggerDecision) -> dict:
        """Translate the failure into a question, ask the hint source, record the exchange."""
        q = self.translate(views, decision)
        question = q.question
        where = self._where()
        hint, source, latency = self._blocking(lambda: self.hints.hint(question, views, decision, step))
        if latency > 0 and not self.realtime:  # a person's thinking time is paid in simulated time, standing
            self.stack.hold()
            self._run_for(latency)
        self.dialogue.record(step=step, trigger=decision.kind, reason=decision.reason, question=question,
                             hint=hint, source=source, latency_s=latency, time=self.robot.time)
        self.trigger_points.append([float(where[0]), float(where[1])])
        exchange = {"question": question, "hint": hint, "source": source, "latency_s": latency,
                    "translator": getattr(q, "source", "offline"),
                    **({"translator_rejected": q.rejected} if getattr(q, "rejected", None) else {})}
        details = getattr(self.hints, "details", None)  # a console's answer: which past steps were looked at
        extra = details() if details is not None else None
        if extra:
            exchange.update(extra)
        return exchange

    def translate(self, views, decision: TriggerDecision) -> TranslatorResult:
        """The question Q_k. With ``dialogue.translator: mllm`` the run's MLLM client writes it, asked like a
        navigation call (cache, replay, re-asks quoting what was wrong, latency paid in robot time); an
        answer that still fails the check after the re-asks gives the template question."""
        if self.translator is not None:
            return self._blocking(lambda: self.translator.ask(views, decision.kind, decision.reason))
        min_fraction = self.cfg.dialogue.min_label_fraction
        order = {"front": 0, "left": 1, "back": 2, "right": 3}
        ordered = sorted(views, key=lambda v: order[slot_of(v)])
        blocks = [TextBlock(translator_situation(views, decision.kind, decision.reason, min_fraction))]
        for v in ordered:
            blocks.append(ImageBlock(view_for_prompt(v)[1], caption=f"[image: {slot_of(v)} view]"))
        prompt = Prompt(system=TRANSLATOR_SYSTEM, blocks=tuple(blocks), expect_json=False)
        result = self._ask(prompt, lambda raw: parse_question(raw, views), reask_template=REASK_QUESTION)
        self.translator_calls += result.attempts
        if result.answer is None:
            why = "; ".join(result.errors) or "no answer"
            return TranslatorResult(offline_question(views, decision.kind, min_fraction), "template", why,
                                    None, prompt.render_text())
        return TranslatorResult(result.answer, "mllm", None, result.raw, prompt.render_text())

    # ---- 3. the navigation prompt with the Navigation Assistance block ---------------------------
    def build_prompt(self, step: int, views, node):
        nav = self.cfg.navigation
        pviews = [view_for_prompt(v) for v in views]
        assistance = self.dialogue.format_block(current_step=step) if self.dialogue.exchanges else None
        if self.gta is not None:
            marked = self.gta.marked_views(views, {h: labels for h, _, labels in pviews})
            return build_gta_prompt(self.instruction, self.history, assistance, marked, self.gta.map_text(),
                                    self.gta.map_png(), step=step, reasoning=nav.reasoning)
        map_text = None
        if nav.agent == "mapgpt":
            nodes, edges = self.topo.as_prompt_data()
            map_text = format_topological_map(nodes, edges, node, self.topo.visits,
                                              math.degrees(self.stack.pose2d[2]))
        return build_nav_prompt(nav.agent, self.instruction, self.history, assistance, pviews,
                                map_text=map_text, step=step, reasoning=nav.reasoning)

    # ---- 4. the MLLM call, concurrent with control (re-asks and fallback inside) ----------------
    def ask_mllm(self, prompt, views=None) -> AskResult:
        def parse_on_map(raw: str) -> NavAnswer:
            """The answer, its target checked on the map (a refusal is quoted back when it asks again)."""
            answer = parse_nav_answer(raw)
            self._gta_target = None if answer.stop else self.gta.check_answer(views, answer, self.wp_params)
            return answer

        result = self._ask(prompt, parse_on_map if self.gta is not None else parse_nav_answer)
        self.mllm_calls += result.attempts
        self.mllm_latency.append(result.charged_s)
        return result

    def _ask(self, prompt, parse, reask_template: str | None = None) -> AskResult:
        """One validated call to the run's client, its latency paid in robot time (navigation and translator)."""
        lat = self.cfg.mllm.latency
        # Ticks before the answer is back never exceed what the call will be charged, so the total
        # simulated time of a call is exactly its charged latency (deterministic, replayable):
        # measured -> paced by the wall clock; fixed/uniform -> at most the smallest possible charge.
        cap = {"measured": math.inf, "fixed": lat.fixed_s, "uniform": lat.uniform_s[0]}[lat.mode]
        if self.cfg.mllm.backend in ("offline", "replay") and lat.mode == "measured" and not self.realtime:
            # these clients report their latency themselves (0 for the stand-in, the recorded one for a
            # replay): nothing may run before it is known, or a run would depend on the wall clock
            cap = 0.0
        if self.realtime:
            cap = math.inf  # the robot's time is the wall clock's: it never waits for the model
        t0 = self.robot.time
        if self.cfg.navigation.while_thinking == "hold":
            self.stack.hold()
        result: AskResult = self._beside_control(
            lambda: ask_validated(self.client, prompt, parse, max_reasks=self.cfg.mllm.max_reasks,
                                  latency=self.latency, **({"reask_template": reask_template} if reask_template else {})),
            cap_s=cap, hold=False)
        # latency is paid in robot time: keep ticking until the charged time has passed
        remaining = result.charged_s - (self.robot.time - t0)
        if remaining > 0:
            self._run_for(remaining)
        self._count_failed_requests(result)
        return result

    def _count_failed_requests(self, result: AskResult) -> None:
        """N failed requests in a row (a dead server, not bad answers) end the episode as aborted_mllm."""
        for attempt in result.history:
            self._failed_requests = self._failed_requests + 1 if attempt.kind == "request_failed" else 0
        limit = self.cfg.mllm.max_consecutive_failures
        if limit and self._failed_requests >= limit:
            self.aborted = True

    # ---- 5. waypoint and tracking ---------------------------------------------------------------
    def act(self, views, answer) -> tuple[dict | None, str]:
        """What the answer asks for: stop, walk to its waypoint, or (no usable answer) stay."""
        if answer is None and self.aborted:
            return None, f"aborted: {self._failed_requests} failed MLLM requests in a row"
        if answer is None:
            self.fallbacks += 1
            self.history.append("(No decision at this step; stayed in place.)")
            return None, "The model gave no usable answer; held position."
        if answer.stop:
            return None, "stop"
        return self.walk_to(views, answer)

    def walk_to(self, views, answer) -> tuple[dict, str]:
        """Turn the answer into a waypoint and track it until arrived, blocked or timed out."""
        start = [float(x) for x in self.stack.pose2d]  # where the step starts, in the odometry frame
        if self._replayed_moves:
            move = self._replayed_moves.popleft()
            if self._moves_origin is None:  # the first step: where each run's odometry frame starts
                self._moves_origin = (move["from"], start)
            goal, path = repeat_move(move, *self._moves_origin)
            began, _ = repeat_move({"goal": move["from"][:2]}, *self._moves_origin)
            replan = bool(np.linalg.norm(began - start[:2]) > REPLAN_OFF_M)
            if replan:  # the recorded path starts elsewhere: to its goal by the free space seen from here
                goal, _, path = FreeSpace(views, np.asarray(start[:2]), self.wp_params).reachable_path(
                    np.asarray(start[:2]), goal)
            status, outcome, travelled = self._track(goal, path)
            info = {"replayed_move": True, "replanned": replan, "from_odom": start,
                    "path_odom": None if path is None else np.asarray(path).tolist()}
            return self._walked(answer, goal, status, outcome, travelled, info)
        if self.gta is not None and self._gta_target is not None:  # the map's path to a checked target
            target = self._gta_target
            status, outcome, travelled = self._track(target.path[-1], target.path)
            marker = next(((m.heading, m.u, m.v) for m in self.gta.markers if m.candidate == answer.candidate), None)
            info = {"candidate": target.candidate, "path_m": target.path_m, "corners": max(0, len(target.path) - 2),
                    "map": self.gta.record(), "from_odom": start, "path_odom": np.asarray(target.path).tolist()}
            return self._walked(answer, target.path[-1], status, outcome, travelled, info, marker)
        robot_xy = self.stack.pose2d[:2]
        free = FreeSpace(views, robot_xy, self.wp_params)
        wp = waypoint_from_answer(views, answer.view, answer.u, answer.v, robot_xy, self.wp_params, free)
        status, outcome, travelled = self._track(wp.xy, wp.path)
        info = {"raw_odom": wp.raw.tolist(), "depth_hit": wp.depth_hit, "moved_m": wp.moved_m, "path_m": wp.path_m,
                "corners": len(wp.path) - 2 if wp.path is not None else 0, "from_odom": start,
                "path_odom": None if wp.path is None else np.asarray(wp.path).tolist()}
        return self._walked(answer, wp.xy, status, outcome, travelled, info)

    def _track(self, goal_xy, path) -> tuple[str, str, float]:
        """Follow ``path`` (around a doorway's corner, not through its jamb) or go straight to ``goal_xy`` until
        the step is done; (tracker status, outcome sentence, metres travelled)."""
        start_xy = self._where()[:2]
        self._start_yaw = float(self.pose.pose()[2])  # the robot's own estimate: what it can tell of its turning
        if path is not None and len(path) > 2:
            self.stack.follow(path)
        else:
            self.stack.go_to(*goal_xy)
        self._blocked_ticks = self._blocked_ticks_in_step = 0
        self._run_until(self._step_done, self.cfg.navigation.step_timeout_s)
        travelled = float(np.linalg.norm(self._where()[:2] - start_xy))
        status = self.stack.tracker.status.value
        if self._halted() and status != "arrived":
            status = "halted"
        outcome = {"arrived": "Reached it.", "blocked": "Stopped: obstacle ahead.",
                   "stalled": "Stopped: stuck, no progress; backed off.", "active": "Did not get there in time.",
                   "halted": "Stopped: the supervisor halted the robot."}.get(status, "")
        self.stack.hold()
        return status, outcome, travelled

    def _walked(self, answer, goal_xy, status, outcome, travelled, info, marker=None) -> tuple[dict, str]:
        """The step's history line and waypoint record."""
        turned = math.degrees(math.remainder(float(self.pose.pose()[2]) - self._start_yaw, math.tau))
        self.history.append(describe_action(answer, travelled, outcome, turned, marker=marker))
        wxy = self.pose.to_map(goal_xy)
        self.waypoints.append([float(wxy[0]), float(wxy[1])])
        waypoint = {"odom_xy": [float(goal_xy[0]), float(goal_xy[1])], "world_xy": wxy.tolist(), **info,
                    "status": status, "travelled_m": travelled}
        return waypoint, outcome

    def _step_done(self) -> bool:
        """Arrived, halted by the supervisor, stuck and backed off, or the safety stop has held the robot for a
        while (the next step re-plans)."""
        tracker = self.stack.tracker
        if self.stack.arrived or self._halted() or (tracker.status.value == "stalled" and not tracker.backing_off):
            return True
        if tracker.status.value == "blocked":
            # while the robot still turns to face its target, the stop only holds its forward motion; once it
            # faces the target and is still held, the way is shut: give up sooner
            self._blocked_ticks += 1
            self._blocked_ticks_in_step += 1
            if tracker.turning_to_target:
                self._blocked_ticks = 0
            return (self._blocked_ticks * self.robot.dt > BLOCKED_GIVE_UP_S
                    or self._blocked_ticks_in_step * self.robot.dt > BLOCKED_TURNING_GIVE_UP_S)
        self._blocked_ticks = 0
        return False

    # ---- 6. the record of the step -------------------------------------------------------------
    def record_step(self, prompt, result: AskResult, log: StepLog) -> None:
        record = {"step": log.step, "prompt": self.recorder.prompt_record(log.step, prompt), "ask": result.to_record()}
        record.update({"trigger": log.trigger, "exchange": log.exchange, "answer": log.answer,
                       "waypoint": log.waypoint, "pose_est_world": log.pose_est_world,
                       "views": self._view_angles})
        if log.pose_gt_world is not None:
            record["pose_gt_world"] = log.pose_gt_world
        record["time"] = log.time
        record = redact_obj(record, extra=[key_var(self.cfg.mllm)])
        self.recorder.transcript(record)
        self.observer.step_recorded(self, record)

    # ---- the control loop -----------------------------------------------------------------------
    def _tick(self) -> None:
        self.stack.tick()
        t = self.robot.time
        for hook in self.tick_hooks:
            hook(t)  # may raise LoopStop
        if t >= self._next_sample:
            self._next_sample = t + SAMPLE_PERIOD
            e = self.pose.pose()
            g = self.truth() if self.truth is not None else None
            if g is not None:
                self.truth_track.append([t, *g])
            self.est_track.append([t, *e])
            self.recorder.log_pose(t, e, g)
            self.observer.sampled(self, t)
        self._watch_falls()

    def _watch_falls(self) -> None:
        self._ticks += 1
        if not self.fell and self.fall_check is not None and self._ticks % FALL_CHECK_TICKS == 0:
            info = self.fall_check()
            if info is not None:
                self.fell, self.fall_info = True, info

    def _sweep_tick(self, state):
        """The control tick during a sweep (the capture steps the robot itself): the hooks and the fall
        check still run, so a watchdog keeps watching and a fall is seen while the camera turns."""
        cmd = self.stack.control_tick(state)
        for hook in self.tick_hooks:
            hook(state.time)  # may raise LoopStop
        self._watch_falls()
        return cmd

    def _run_until(self, done: Callable[[], bool], max_s: float) -> None:
        t_end = self.robot.time + max_s
        while not done() and self.robot.time < t_end and not self.fell:
            self._tick()

    def _run_for(self, seconds: float) -> None:
        self._run_until(lambda: False, seconds)

    def _blocking(self, work: Callable[[], Any]) -> Any:
        """A call that may wait (for a person, a model): in simulation it runs while simulated time
        stands still; in real time it runs beside the control loop, holding the robot in place."""
        return self._beside_control(work) if self.realtime else work()

    def _beside_control(self, work: Callable[[], Any], cap_s: float = math.inf, hold: bool = True) -> Any:
        """Run ``work`` in a thread while the control loop ticks: at most ``cap_s`` of robot time
        before it returns, and never ahead of the wall clock (a simulator could otherwise run away)."""
        box: dict = {}

        def run():
            try:
                box["result"] = work()
            except BaseException as exc:  # noqa: BLE001 - re-raised in the control thread below
                box["error"] = exc

        worker = threading.Thread(target=run, name="t2e-think", daemon=True)
        t0 = self.robot.time
        wall0 = time.monotonic()
        if hold:
            self.stack.hold()
        worker.start()
        while worker.is_alive() and not self.fell:
            elapsed = self.robot.time - t0
            if elapsed + self.robot.dt <= min(cap_s, time.monotonic() - wall0):
                self._tick()
            else:
                worker.join(timeout=0.001)
        worker.join()
        if "error" in box:
            raise box["error"]
        return box["result"]

    # ---- helpers --------------------------------------------------------------------------------
    def _halted(self) -> bool:
        return self.halt is not None and bool(self.halt())

    def live_state(self) -> dict:
        """What a supervisor watches now: the estimate, speed, tracker, the monitor's quantities against
        their thresholds, odometry health. Estimate only (no ground truth), as the robot knows it."""
        dia = self.cfg.dialogue
        est = self.pose.pose()
        loco_est = getattr(self.stack.loco, "estimate", None)
        speed = float(np.linalg.norm(loco_est.vel[:2])) if loco_est is not None else None
        positions = self.monitor.positions
        repeat_now = repeat_count(positions, dia.repeat_radius) if positions else 0
        means = deviation_means(self.monitor.goal_distances, dia.deviation_window)
        odo = self.stack.odometry
        state = {
            "time": round(float(self.robot.time), 2),
            "pose_est": [round(float(v), 3) for v in est],
            "speed": None if speed is None else round(speed, 3),
            "tracker": self.stack.tracker.status.value,
            "obstacle_ahead_m": round(float(self.stack.tracker.obstacle_distance), 2),
            "monitor": {
                "trigger": dia.trigger, "count": self.monitor.count,
                "repeat": {"visits": repeat_now, "fires_at": dia.repeat_count, "radius_m": dia.repeat_radius},
                "deviation": {"window": dia.deviation_window,
                              "before_m": None if means is None else round(means[0], 3),
                              "now_m": None if means is None else round(means[1], 3)},
            },
            "odometry": None if odo is None else {
                "frames": odo.stats.frames, "fused": odo.stats.fused, "degenerate": odo.stats.degenerate_frames,
                "map_resets": odo.stats.map_resets},
            "fell": self.fell,
        }
        return state

    def _where(self) -> np.ndarray:
        """Where the robot is for measuring its own progress: the truth where there is one."""
        return self.truth() if self.truth is not None else self.pose.pose()

    def _say_progress(self, step: int) -> None:
        msg = f"step {step + 1}/{self.cfg.navigation.max_steps}  t={self.robot.time:6.1f} s"
        if self.step_status is not None:
            msg += "  " + self.step_status()
        self.progress(msg)

    def _outcome(self, steps, stop_called, exit_reason, stopped_by, wall_s) -> LoopOutcome:
        return LoopOutcome(
            steps=steps, stop_called=stop_called, exit_reason=exit_reason, stopped_by=stopped_by,
            fell=self.fell, fall_info=self.fall_info,
            estimate=np.array(self.est_track) if self.est_track else np.zeros((0, 4)),
            truth=np.array(self.truth_track) if self.truth is not None else None,
            waypoints=self.waypoints, trigger_points=self.trigger_points, mllm_calls=self.mllm_calls,
            translator_calls=self.translator_calls, fallbacks=self.fallbacks, mllm_latency=self.mllm_latency, interventions=self.monitor.count,
            time_s=self.robot.time, wall_s=wall_s)

    def summary(self, outcome: LoopOutcome) -> dict:
        """The metrics a run without ground truth can report (the field's metrics.json)."""
        lat = np.array(outcome.mllm_latency) if outcome.mllm_latency else np.zeros(1)
        est = outcome.estimate
        path = float(np.linalg.norm(np.diff(est[:, 1:3], axis=0), axis=1).sum()) if len(est) > 1 else 0.0
        return {
            "steps": len(outcome.steps), "stop_called": outcome.stop_called, "exit_reason": outcome.exit_reason,
            "fell": outcome.fell, "fall": outcome.fall_info,
            "mllm_calls": outcome.mllm_calls, "translator_calls": outcome.translator_calls,
            "fallbacks": outcome.fallbacks,
            "api_calls": 0 if self.cfg.mllm.backend in ("offline", "replay") else int(
                getattr(self.client, "api_calls", outcome.mllm_calls)),
            "mllm_latency_s_mean": round(float(lat.mean()), 3),
            "trigger": self.cfg.dialogue.trigger, "count": outcome.interventions,
            "rate": round(outcome.interventions / len(outcome.steps), 4) if outcome.steps else 0.0,
            "agent": self.cfg.navigation.agent, "mllm": self.cfg.mllm.backend,
            "estimated_path_m": round(path, 3),
            "final_pose_est": np.round(est[-1, 1:4], 3).tolist() if len(est) else None,
            "time_s": round(outcome.time_s, 2), "wall_time_s": round(outcome.wall_s, 1),
            "odometry_degenerate_frames": (self.stack.odometry.stats.degenerate_frames
                                           if self.stack.odometry is not None else None),
            "run_dir": str(self.recorder.dir),
        }
