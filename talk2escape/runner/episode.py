"""The episode runner: the one place where the simulated world, its ground truth and the robot
stack meet.

It wires a house world and the Go2 (SimGo2), the robot stack (locomotion, odometry, tracker), the
navigation agent (prompt -> MLLM -> (view, u, v) -> waypoint), and the Talk2Escape dialogue (monitor
-> translator -> oracle or human -> Navigation Assistance). Ground truth (the goal, the geodesic
map) reaches only the monitor's goal distance, the oracle and the metrics, from here.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.dialogue.assistance import DialogueHistory
from talk2escape.dialogue.human import HumanChannel
from talk2escape.dialogue.oracle import make_oracle
from talk2escape.dialogue.translator import make_translator
from talk2escape.dialogue.triggers import DialogueMonitor, make_trigger
from talk2escape.navigation.episodes import Episode
from talk2escape.navigation.metrics import episode_metrics
from talk2escape.navigation.mllm.ask import AskResult, LatencyModel, ask_validated
from talk2escape.navigation.mllm.factory import key_var, make_client
from talk2escape.navigation.mllm.keys import redact_obj
from talk2escape.navigation.mllm.prompt import MllmClient
from talk2escape.navigation.mllm.schema import parse_nav_answer
from talk2escape.navigation.offline_agent import OfflineMllm
from talk2escape.navigation.prompts import build_nav_prompt, describe_action, format_topological_map
from talk2escape.navigation.stack import RobotStack
from talk2escape.navigation.waypoints import FreeSpace, TopologicalGraph, WaypointParams, waypoint_from_answer
from talk2escape.perception.depth_odometry import planar, pose2d_to_matrix
from talk2escape.perception.prompt_views import view_for_prompt
from talk2escape.robot.capture import capture_views
from talk2escape.robot.sim import SimGo2
from talk2escape.runner.recorder import RunRecorder
from talk2escape.sim.worlds import Pose2D, world_for_scene

FALL_HEIGHT = 0.15
FALL_ANGLE = 0.8
SAMPLE_PERIOD = 0.1  # s between recorded trajectory samples
FALL_GIVE_UP_S = 15.0  # s down (ground truth) after which a fall counts as not recovered
BLOCKED_GIVE_UP_S = 2.0  # s held by the safety stop before the step ends and the agent re-plans


@dataclass
class StepLog:
    step: int
    time: float
    pose_est_world: list[float]
    pose_gt_world: list[float]
    trigger: dict
    exchange: dict | None
    answer: dict | None
    waypoint: dict | None
    outcome: str


@dataclass
class EpisodeOutcome:
    metrics: dict
    steps: list[StepLog] = field(default_factory=list)
    run_dir: Path | None = None


class EpisodeRunner:
    def __init__(self, cfg: RunConfig, episode: Episode, run_dir: str | Path,
                 client: MllmClient | None = None, human: HumanChannel | None = None,
                 progress: Callable[[str], None] | None = None):
        self.cfg = cfg
        self.episode = episode
        self.run_dir = Path(run_dir)
        self.progress = progress or (lambda msg: None)
        self.recorder = RunRecorder(self.run_dir, cfg)
        self.world = world_for_scene(episode.scene_id)
        start = episode.start_ours
        self.start = Pose2D(float(start[0]), float(start[1]), float(episode.start_yaw))
        self.robot = SimGo2(cfg, world=self.world, start=self.start)
        self.stack = RobotStack(self.robot, cfg)
        # world <- odom, fixed once when the estimator starts (the odometry frame is wherever the
        # estimator put its origin; only metrics, maps and the monitor need it in the world frame)
        self.world_T_odom: np.ndarray | None = None
        self.goal = np.asarray(episode.goal_ours[:2], float)
        self.geodesic = self.world.geodesic()
        self.offline = OfflineMllm()
        self.client = client or make_client(cfg.mllm, self.run_dir, offline=self.offline)
        self.latency = LatencyModel.from_config(cfg.mllm.latency, seed=cfg.seed)
        self.monitor = DialogueMonitor(make_trigger(cfg, human_poll=self._human_poll if cfg.dialogue.trigger == "human" else None))
        self.translator = make_translator(cfg)
        self.oracle = make_oracle(cfg)
        self.human = human
        self.dialogue = DialogueHistory()
        self.topo = TopologicalGraph(cfg.navigation.topo_merge_m)
        self.wp_params = WaypointParams(max_step=cfg.navigation.max_step_m)
        self.history: list[str] = []
        self.gt_track: list[list[float]] = []
        self.est_track: list[list[float]] = []
        self._next_sample = 0.0
        self._blocked_ticks = 0
        self.fell = False  # a fall that ended the episode (not recovered)
        self.fall_info: dict | None = None  # the first fall
        self.falls, self.recoveries, self.fall_time_lost = 0, 0, 0.0
        self.fall_log: list[dict] = []
        self._down_since: float | None = None
        if cfg.locomotion.fall_recovery is None:  # unset: in simulation the robot gets up again
            self.stack.loco.fall_recovery = True
        self.fallbacks = 0
        self.mllm_calls = 0
        self.mllm_latency: list[float] = []
        self.waypoints: list[list[float]] = []
        self.trigger_points: list[list[float]] = []

    # ---- poses --------------------------------------------------------------------------------
    def est_world(self) -> np.ndarray:
        if self.world_T_odom is None:
            gt = self.gt_world()
            self.world_T_odom = pose2d_to_matrix(gt) @ np.linalg.inv(pose2d_to_matrix(planar(self.stack.odom_T_base)))
        return planar(self.world_T_odom @ self.stack.odom_T_base)

    def gt_world(self) -> np.ndarray:
        gt = self.robot.ground_truth()
        return np.array([gt.pos[0], gt.pos[1], gt.yaw])

    def _tick(self) -> None:
        self.stack.tick()
        t = self.robot.time
        gt = self.robot.ground_truth()
        if t >= self._next_sample:
            self._next_sample = t + SAMPLE_PERIOD
            g, e = np.array([gt.pos[0], gt.pos[1], gt.yaw]), self.est_world()
            self.gt_track.append([t, *g])
            self.est_track.append([t, *e])
            self.recorder.log_pose(t, g, e)
        if not self.fell:
            self._watch_falls(t, gt)

    def _watch_falls(self, t: float, gt) -> None:
        """Falls (ground truth), recoveries and the time they cost (issue 11). A fall the controller gets up
        from lets the episode go on; one it cannot recover from (or with recovery off) ends it as before."""
        loco = self.stack.loco
        down = gt.pos[2] < FALL_HEIGHT or abs(gt.rpy[0]) > FALL_ANGLE or abs(gt.rpy[1]) > FALL_ANGLE
        if down and self._down_since is None:
            self._down_since = t
            self.falls += 1
            v = loco.command
            info = {"time": round(t, 3), "pos": gt.pos.round(3).tolist(), "rpy": gt.rpy.round(3).tolist(),
                    "command": np.round(v, 3).tolist(), "tracker": self.stack.tracker.status.value,
                    "obstacle_ahead_m": round(self.stack.tracker.obstacle_distance, 3), "recovered": False}
            self.fall_log.append(info)
            self.fall_info = self.fall_info or info
        if self._down_since is None:
            return
        if not down and loco.mode == "balance":
            self.recoveries += 1
            self.fall_time_lost += t - self._down_since
            self.fall_log[-1]["recovered"] = True
            self.fall_log[-1]["time_lost_s"] = round(t - self._down_since, 3)
            self._down_since = None
        elif not loco.fall_recovery or loco.recovery_failed or t - self._down_since > FALL_GIVE_UP_S:
            self.fell = True

    def _step_done(self) -> bool:
        """Arrived, or the safety stop has held the robot for a while (the next step re-plans)."""
        if self.stack.arrived:
            return True
        if self.stack.tracker.status.value == "blocked":
            self._blocked_ticks += 1
            return self._blocked_ticks * self.robot.dt > BLOCKED_GIVE_UP_S
        self._blocked_ticks = 0
        return False

    def _run_until(self, done: Callable[[], bool], max_s: float) -> None:
        t_end = self.robot.time + max_s
        while not done() and self.robot.time < t_end and not self.fell:
            self._tick()

    # ---- dialogue -----------------------------------------------------------------------------
    def _human_poll(self, step: int):
        if self.human is None:
            return False, 0.0
        return self.human.poll_intervene(step)

    def _goal_distance(self, xy: np.ndarray) -> float:
        return float(np.linalg.norm(xy[:2] - self.goal))  # d_t of the paper: planar Euclidean

    def _intervene(self, step: int, views, decision) -> dict:
        q = self.translator.ask(views, decision.kind, decision.reason)
        question = q.question
        gt = self.gt_world()
        if self.cfg.dialogue.trigger == "human" and self.human is not None:
            paths = self.recorder.view_paths(step)
            ans = self.human.ask(question, image_paths=paths, timeout_s=self.cfg.dialogue.human_timeout_s)
            hint, source, latency = ans.text, "human", ans.latency_s
        else:
            path = self.geodesic.path(gt[:2], self.goal) if self.cfg.dialogue.oracle == "geodesic" else None
            hint = self.oracle(gt[:2], gt[2], self.goal, path)
            source, latency = "oracle", 0.0
        if latency > 0:  # a person's thinking time is paid in simulated time, standing
            self.stack.hold()
            self._run_until(lambda: False, latency)
        self.dialogue.record(step=step, trigger=decision.kind, reason=decision.reason, question=question,
                                  hint=hint, source=source, latency_s=latency, time=self.robot.time)
        self.trigger_points.append([float(gt[0]), float(gt[1])])
        return {"question": question, "hint": hint, "source": source, "latency_s": latency,
                "translator": getattr(q, "source", "offline")}

    # ---- the MLLM call, concurrent with control ----------------------------------------------
    def _ask(self, prompt) -> AskResult:
        box: dict = {}

        def work():
            try:
                box["result"] = ask_validated(self.client, prompt, parse_nav_answer,
                                              max_reasks=self.cfg.mllm.max_reasks, latency=self.latency)
            except BaseException as exc:  # noqa: BLE001 - replay misses end the run, reported below
                box["error"] = exc

        worker = threading.Thread(target=work, name="mllm-call", daemon=True)
        t_sim0 = self.robot.time
        lat = self.cfg.mllm.latency
        # Ticks before the answer is back never exceed what the call will be charged, so the total
        # simulated time of a call is exactly its charged latency (deterministic, replayable):
        # measured -> paced by the wall clock; fixed/uniform -> at most the smallest possible charge.
        cap = {"measured": math.inf, "fixed": lat.fixed_s, "uniform": lat.uniform_s[0]}[lat.mode]
        if self.cfg.mllm.backend in ("offline", "replay") and lat.mode == "measured":
            # these clients report their latency themselves (0 for the stand-in, the recorded one for a
            # replay): nothing may run before it is known, or a run would depend on the wall clock
            cap = 0.0
        wall0 = time.monotonic()
        worker.start()
        if self.cfg.navigation.while_thinking == "hold":
            self.stack.hold()
        # the robot keeps running its control loop while the model thinks
        while worker.is_alive() and not self.fell:
            elapsed = self.robot.time - t_sim0
            if elapsed + self.robot.dt <= min(cap, time.monotonic() - wall0):
                self._tick()
            else:
                worker.join(timeout=0.001)
        worker.join()
        if "error" in box:
            raise box["error"]
        result: AskResult = box["result"]
        # latency is paid in simulated time: keep ticking until the charged time has passed
        remaining = result.charged_s - (self.robot.time - t_sim0)
        if remaining > 0:
            self._run_until(lambda: False, remaining)
        self.mllm_calls += result.attempts
        self.mllm_latency.append(result.charged_s)
        return result

    # ---- the episode --------------------------------------------------------------------------
    def run(self) -> EpisodeOutcome:
        cfg, nav = self.cfg, self.cfg.navigation
        wall0 = time.monotonic()
        self.recorder.start(self.episode)
        self._tick()
        self.est_world()  # align the odometry frame with the world once, at the start
        self._run_until(lambda: False, nav.settle_s)
        steps: list[StepLog] = []
        stop_called = False
        for step in range(nav.max_steps):
            if self.fell or time.monotonic() - wall0 > nav.max_wall_s:
                break
            self.progress(f"step {step + 1}/{nav.max_steps}  t={self.robot.time:6.1f} s  "
                          f"d_goal={self._goal_distance(self.gt_world()):.1f} m")
            # 1. look around: the servo sweeps, the legs keep balancing
            self.stack.hold()
            self.stack.sweeping = True
            views = capture_views(self.robot, cfg.servo, lambda: self.stack.odom_T_base, on_tick=self.stack.control_tick)
            self.stack.sweeping = False
            est, gt = self.est_world(), self.gt_world()
            self.recorder.save_views(step, views)
            node = self.topo.visit(planar(self.stack.odom_T_base)[:2])
            # 2. the monitor and, if it fires, the dialogue
            mon_pose = gt if cfg.dialogue.pose_source == "ground_truth" else est
            decision = self.monitor.observe(mon_pose[:2], self._goal_distance(mon_pose))
            exchange = self._intervene(step, views, decision) if decision.fire else None
            # 3. the navigation prompt
            pviews = [view_for_prompt(v) for v in views]
            map_text = None
            if nav.agent == "mapgpt":
                nodes, edges = self.topo.as_prompt_data()
                map_text = format_topological_map(nodes, edges, node, self.topo.visits,
                                                  math.degrees(planar(self.stack.odom_T_base)[2]))
            assistance = self.dialogue.format_block(current_step=step) if self.dialogue.exchanges else None
            prompt = build_nav_prompt(nav.agent, self.episode.text, self.history, assistance, pviews,
                                      map_text=map_text, step=step)
            result = self._ask(prompt)
            answer = result.answer
            record = {"step": step, "prompt": self.recorder.prompt_record(step, prompt), "ask": result.to_record()}
            waypoint = None
            if answer is None:
                self.fallbacks += 1
                outcome = "The model gave no usable answer; held position."
                self.history.append("(No decision at this step; stayed in place.)")
            elif answer.stop:
                stop_called = True
                outcome = "stop"
            else:
                robot_xy = planar(self.stack.odom_T_base)[:2]
                free = FreeSpace(views, robot_xy, self.wp_params)
                wp = waypoint_from_answer(views, answer.view, answer.u, answer.v, robot_xy, self.wp_params, free)
                start_xy = self.gt_world()[:2]
                if wp.path is not None and len(wp.path) > 2:
                    self.stack.follow(wp.path)  # around the corner of a doorway, not through its jamb
                else:
                    self.stack.go_to(*wp.xy)
                self._run_until(self._step_done, nav.step_timeout_s)
                travelled = float(np.linalg.norm(self.gt_world()[:2] - start_xy))
                status = self.stack.tracker.status.value
                outcome = {"arrived": "Reached it.", "blocked": "Stopped: obstacle ahead.",
                           "active": "Did not get there in time."}.get(status, "")
                self.stack.hold()
                self.history.append(describe_action(answer, travelled, outcome))
                wxy = (self.world_T_odom @ np.array([wp.xy[0], wp.xy[1], 0.0, 1.0]))[:2]
                self.waypoints.append([float(wxy[0]), float(wxy[1])])
                waypoint = {"odom_xy": wp.xy.tolist(), "world_xy": wxy.tolist(), "raw_odom": wp.raw.tolist(),
                            "depth_hit": wp.depth_hit, "moved_m": wp.moved_m, "path_m": wp.path_m,
                            "corners": len(wp.path) - 2 if wp.path is not None else 0,
                            "status": status, "travelled_m": travelled}
            log = StepLog(step, self.robot.time, est.tolist(), gt.tolist(),
                          {"fire": decision.fire, "kind": decision.kind, "reason": decision.reason},
                          exchange, answer.model_dump() if answer is not None else None, waypoint,
                          outcome if isinstance(outcome, str) else "")
            steps.append(log)
            record.update({"trigger": log.trigger, "exchange": exchange, "answer": log.answer, "waypoint": waypoint,
                           "pose_est_world": log.pose_est_world, "pose_gt_world": log.pose_gt_world,
                           "time": log.time})
            self.recorder.transcript(redact_obj(record, extra=[key_var(cfg.mllm)]))
            if stop_called or self.fell:
                break
        metrics = self._metrics(steps, stop_called, time.monotonic() - wall0)
        self.recorder.finish(self.episode, metrics, np.array(self.gt_track), np.array(self.est_track),
                             self.waypoints, self.trigger_points, self.world)
        self.robot.close()
        return EpisodeOutcome(metrics, steps, self.run_dir)

    def _metrics(self, steps: list[StepLog], stop_called: bool, wall_s: float) -> dict:
        traj = np.array([[p[1], p[2]] for p in self.gt_track]) if self.gt_track else np.array([self.gt_world()[:2]])
        traj = np.vstack([traj, self.gt_world()[:2]])
        ref = self.episode.reference_path_ours[:, :2]
        gm = self.geodesic
        m = episode_metrics(traj, ref, self.goal, lambda p: gm.distance(p[:2], self.goal),
                            d0=self.episode.geodesic_distance, stop_called=stop_called,
                            interventions=self.monitor.count, reasoning_steps=len(steps))
        est = np.array(self.est_track)[:, 1:3] if self.est_track else traj[:1]
        gt = np.array(self.gt_track)[:, 1:3] if self.gt_track else traj[:1]
        d = m.as_dict()
        lat = np.array(self.mllm_latency) if self.mllm_latency else np.zeros(1)
        return {
            "episode_id": self.episode.episode_id,
            "scene_id": self.episode.scene_id,
            "ne": round(d["ne"], 3), "osr": d["osr"], "sr": d["sr"], "spl": round(d["spl"], 4),
            "tl": round(d["tl"], 3), "ndtw": round(d["ndtw"], 4), "sdtw": round(d["sdtw"], 4),
            "steps": len(steps), "mllm_calls": self.mllm_calls, "fallbacks": self.fallbacks,
            # requests that went over the network (the offline stand-in and a replay make none)
            "api_calls": 0 if self.cfg.mllm.backend in ("offline", "replay") else int(
                getattr(self.client, "api_calls", self.mllm_calls)),
            "mllm_latency_s_mean": round(float(lat.mean()), 3),
            "trigger": self.cfg.dialogue.trigger, "count": d["count"], "rate": round(d["rate"], 4),
            "stop_called": stop_called, "fell": self.fell, "fall": self.fall_info,
            "falls": self.falls, "recoveries": self.recoveries, "fall_time_lost_s": round(self.fall_time_lost, 2),
            "fall_log": self.fall_log,
            "agent": self.cfg.navigation.agent, "mllm": self.cfg.mllm.backend, "faults": self.cfg.faults.preset,
            "pose_source": self.cfg.dialogue.pose_source,
            "final_est_error_m": round(float(np.linalg.norm(est[-1] - gt[-1])), 3),
            "sim_time_s": round(self.robot.time, 2), "wall_time_s": round(wall_s, 1),
            "odometry_degenerate_frames": (self.stack.odometry.stats.degenerate_frames
                                           if self.stack.odometry is not None else None),
            "run_dir": str(self.run_dir),
        }
