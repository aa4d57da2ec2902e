"""The simulator wiring of the Talk2Escape loop: the one place where the simulated world, its
ground truth and the robot stack meet.

It builds a house world and the Go2 (SimGo2), the robot stack (locomotion, odometry, tracker), the
MLLM client, and everything only the simulator knows: the ground-truth pose (for the logs, the
trigger markers and the fall check), the goal distance for the monitor, the oracle's hint from
ground truth and the geodesic map, and the metrics. Then it hands all of it to
:class:`~talk2escape.mission.loop.Talk2EscapeLoop`, which holds the loop itself (there is no second
copy of it here). Ground truth reaches only the monitor's goal distance, the oracle, the logs and
the metrics, from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.dialogue.hints import HintSource, HumanHintSource, OracleHintSource
from talk2escape.dialogue.human import HumanChannel
from talk2escape.dialogue.oracle import make_oracle
from talk2escape.navigation.episodes import Episode
from talk2escape.navigation.metrics import episode_metrics
from talk2escape.navigation.mllm.factory import make_client
from talk2escape.navigation.mllm.prompt import MllmClient
from talk2escape.navigation.mllm.replay import ReplayMissError
from talk2escape.dialogue.translator import OfflineStandIn
from talk2escape.navigation.offline_agent import OfflineMllm
from talk2escape.navigation.stack import RobotStack
from talk2escape.sim.robot import SimGo2
from talk2escape.mission.map_frame import AlignedEstimate
from talk2escape.mission.loop import (LoopObserver, LoopOutcome, StepLog, StopFlag, Talk2EscapeLoop,
                                     euclidean_goal_distance)
from talk2escape.mission.recorder import RunRecorder
from talk2escape.sim.worlds import Pose2D, world_for_scene

__all__ = ["EpisodeOutcome", "EpisodeRunner", "StepLog", "FALL_HEIGHT", "FALL_ANGLE"]

FALL_HEIGHT = 0.15
FALL_ANGLE = 0.8
FALL_GIVE_UP_S = 15.0  # s down (ground truth) after which a fall counts as not recovered


@dataclass
class EpisodeOutcome:
    metrics: dict
    steps: list[StepLog] = field(default_factory=list)
    run_dir: Path | None = None
    loop: LoopOutcome | None = None  # what the loop returned (exit reason, tracks)


class EpisodeRunner:
    def __init__(self, cfg: RunConfig, episode: Episode, run_dir: str | Path,
                 client: MllmClient | None = None, human: HumanChannel | None = None,
                 progress: Callable[[str], None] | None = None, observer: LoopObserver | None = None):
        """``human`` answers the human trigger: a terminal :class:`HumanChannel`, or the web console's
        :class:`~talk2escape.dialogue.supervisor.SupervisorDesk` (same calls; its Halt ends a walk at once).
        ``observer`` watches the loop (the web console)."""
        self.cfg = cfg
        self.episode = episode
        self.run_dir = Path(run_dir)
        self.recorder = RunRecorder(self.run_dir, cfg)
        self.world = world_for_scene(episode.scene_id)
        start = episode.start_ours
        self.start = Pose2D(float(start[0]), float(start[1]), float(episode.start_yaw))
        self.robot = SimGo2(cfg, world=self.world, start=self.start)
        self.stack = RobotStack(self.robot, cfg)
        # falls: every ground-truth fall is counted; one the controller gets up from lets the
        # episode go on, one it cannot recover from ends it (the loop's fall check then fires)
        if cfg.locomotion.fall_recovery is None:  # unset: in simulation the robot gets up again
            self.stack.loco.fall_recovery = True
        self.fell = False
        self.fall_info: dict | None = None  # the first fall
        self.falls, self.recoveries, self.fall_time_lost = 0, 0, 0.0
        self.fall_log: list[dict] = []
        self._down_since: float | None = None
        self.goal = np.asarray(episode.goal_ours[:2], float)
        self.geodesic = self.world.geodesic()
        self.offline = OfflineStandIn(OfflineMllm())
        self.client = client or make_client(cfg.mllm, self.run_dir, offline=self.offline)
        self.human = human
        # the map frame is the world: the estimate is aligned with ground truth once, at the start
        self.pose = AlignedEstimate(self.stack, start_pose=self.gt_world)
        self.stop_flag = StopFlag()  # SIGINT/SIGTERM (run(handle_signals=True)) end the episode at the next tick
        self.loop = Talk2EscapeLoop(
            cfg, self.stack, episode.text, self.pose, self._hint_source(), self.client, self.recorder,
            goal_distance=euclidean_goal_distance(self.goal),
            human_poll=self._human_poll if cfg.dialogue.trigger == "human" else None,
            truth=self.gt_world, fall_check=self._fall_check,
            title=f"episode {episode.episode_id}: {episode.text}", progress=progress, tick_hooks=[self.stop_flag],
            step_status=lambda: f"d_goal={self._goal_distance(self.gt_world()):.1f} m",
            observer=observer, halt=getattr(human, "halted", None),
            # a re-run on another run's decisions in order ends where that run's answers end
            stop_on=(ReplayMissError,) if cfg.mllm.backend == "replay" and cfg.mllm.replay_order == "sequence" else ())

    # ---- what only the simulator knows ------------------------------------------------------------
    def gt_world(self) -> np.ndarray:
        gt = self.robot.ground_truth()
        return np.array([gt.pos[0], gt.pos[1], gt.yaw])

    def est_world(self) -> np.ndarray:
        return self.pose.pose()

    def _goal_distance(self, xy: np.ndarray) -> float:
        return float(np.linalg.norm(xy[:2] - self.goal))  # d_t of the paper: planar Euclidean

    def _fall_check(self) -> dict | None:
        """The loop's fall check: the first fall's description once a fall ends the episode, else None."""
        if not self.fell:
            self._watch_falls(self.robot.time, self.robot.ground_truth())
        return self.fall_info if self.fell else None

    def _watch_falls(self, t: float, gt) -> None:
        """Falls (ground truth), recoveries and the time they cost. A fall the controller gets up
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

    def _hint_source(self) -> HintSource:
        if self.cfg.dialogue.trigger == "human" and self.human is not None:
            return HumanHintSource(self.human, timeout_s=self.cfg.dialogue.human_timeout_s,
                                   view_paths=self.recorder.view_paths)
        path = self.geodesic.path if self.cfg.dialogue.oracle == "geodesic" else None
        return OracleHintSource(make_oracle(self.cfg), self.gt_world, self.goal, shortest_path=path)

    def _human_poll(self, step: int):
        if self.human is None:
            return False, 0.0
        return self.human.poll_intervene(step)

    # ---- the episode --------------------------------------------------------------------------
    def run(self, handle_signals: bool = False) -> EpisodeOutcome:
        """Run the episode; with ``handle_signals`` (the command line's own run) SIGINT and SIGTERM end it at the
        next tick with its metrics as far as it got (``status: interrupted``) and a closed log."""
        import signal
        import threading

        old = {}
        if handle_signals and threading.current_thread() is threading.main_thread():
            def on_signal(signum, frame):
                self.stop_flag.request(f"interrupted ({signal.Signals(signum).name})")

            old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            out = self.loop.run()  # only the stop flag raises LoopStop here; the metrics stay the paper's
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)
        metrics = self._metrics(out)
        if self.stop_flag.reason is not None:
            metrics.update(status="interrupted", exit_reason=self.stop_flag.reason)
        self.recorder.finish(metrics, out.estimate, out.waypoints, out.trigger_points,
                             ground_truth=out.truth, world=self.world, episode=self.episode)
        self.robot.close()
        return EpisodeOutcome(metrics, out.steps, self.run_dir, loop=out)

    def _metrics(self, out: LoopOutcome) -> dict:
        gt_track, est_track, steps = out.truth, out.estimate, out.steps
        traj = gt_track[:, 1:3] if len(gt_track) else np.array([self.gt_world()[:2]])
        traj = np.vstack([traj, self.gt_world()[:2]])
        ref = self.episode.reference_path_ours[:, :2]
        gm = self.geodesic
        m = episode_metrics(traj, ref, self.goal, lambda p: gm.distance_from_anywhere(p[:2], self.goal),
                            d0=self.episode.geodesic_distance, stop_called=out.stop_called,
                            interventions=out.interventions, reasoning_steps=len(steps))
        est = est_track[:, 1:3] if len(est_track) else traj[:1]
        gt = gt_track[:, 1:3] if len(gt_track) else traj[:1]
        d = m.as_dict()
        lat = np.array(out.mllm_latency) if out.mllm_latency else np.zeros(1)
        return {
            "episode_id": self.episode.episode_id,
            "scene_id": self.episode.scene_id,
            "ne": round(d["ne"], 3), "osr": d["osr"], "sr": d["sr"], "spl": round(d["spl"], 4),
            "tl": round(d["tl"], 3), "ndtw": round(d["ndtw"], 4), "sdtw": round(d["sdtw"], 4),
            "steps": len(steps), "mllm_calls": out.mllm_calls, "translator_calls": out.translator_calls,
            "fallbacks": out.fallbacks,
            # requests that went over the network (the offline stand-in and a replay make none)
            "api_calls": 0 if self.cfg.mllm.backend in ("offline", "replay") else int(
                getattr(self.client, "api_calls", out.mllm_calls)),
            "mllm_latency_s_mean": round(float(lat.mean()), 3),
            "trigger": self.cfg.dialogue.trigger, "count": d["count"], "rate": round(d["rate"], 4),
            "stop_called": out.stop_called, "fell": out.fell, "fall": out.fall_info,
            # aborted_mllm: the model stopped answering; a campaign counts it as failed, not as navigation
            "status": "aborted_mllm" if out.exit_reason == "aborted_mllm" else "ok",
            "falls": self.falls, "recoveries": self.recoveries, "fall_time_lost_s": round(self.fall_time_lost, 2),
            "fall_log": self.fall_log,
            "agent": self.cfg.navigation.agent, "mllm": self.cfg.mllm.backend, "faults": self.cfg.faults.preset,
            "pose_source": self.cfg.dialogue.pose_source,
            "final_est_error_m": round(float(np.linalg.norm(est[-1] - gt[-1])), 3),
            "sim_time_s": round(self.robot.time, 2), "wall_time_s": round(out.wall_s, 1),
            "odometry_degenerate_frames": (self.stack.odometry.stats.degenerate_frames
                                           if self.stack.odometry is not None else None),
            "run_dir": str(self.run_dir),
        }
