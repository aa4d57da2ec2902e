"""The Talk2Escape loop without ground truth: what `t2e deploy` runs, here on the MuJoCo Go2 seen
only through the Robot protocol (no world, no ground truth, no goal), with a hint source.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from talk2escape.config import RunConfig
from talk2escape.dialogue.translator import OfflineStandIn
from talk2escape.navigation.episodes import find_episode, load_default_episodes
from talk2escape.navigation.mllm.factory import make_client
from talk2escape.navigation.offline_agent import OfflineMllm
from talk2escape.navigation.stack import RobotStack
from talk2escape.robot.interface import Robot
from talk2escape.mission.map_frame import AlignedEstimate
from talk2escape.mission.loop import GoalRequired, LoopStop, StopFlag, Talk2EscapeLoop
from talk2escape.mission.recorder import RunRecorder

EASY_EPISODE = 3  # house 0, the goal landmark visible from the start (as in test_episode.py)
LOOP_PY = Path(__file__).resolve().parents[1] / "talk2escape" / "mission" / "loop.py"


class RobotOnly:
    """The simulated Go2 behind the Robot protocol and nothing else: no ground_truth(), no world."""

    def __init__(self, robot):
        self._robot = robot
        self.dt = robot.dt
        self.commands = 0

    def read_state(self):
        return self._robot.read_state()

    def write_command(self, cmd):
        self.commands += 1
        self._robot.write_command(cmd)

    def step(self):
        self._robot.step()

    def command_servo(self, angle):
        self._robot.command_servo(angle)

    def read_servo(self):
        return self._robot.read_servo()

    def grab_frame(self):
        return self._robot.grab_frame()

    @property
    def time(self):
        return self._robot.time


class ScriptedHints:
    """A hint source that answers every question with the same sentence and remembers the questions."""

    def __init__(self, text: str):
        self.text = text
        self.asked: list[tuple[int, str, int]] = []

    def hint(self, question, views, decision, step):
        self.asked.append((step, question, len(views)))
        return self.text, "scripted", 0.0


def _sim_robot(cfg: RunConfig):
    """A MuJoCo Go2 at the easy episode's start; the test keeps the SimGo2, the loop gets RobotOnly."""
    from talk2escape.sim.robot import SimGo2
    from talk2escape.sim.worlds import Pose2D, world_for_scene

    ep = find_episode(load_default_episodes(), EASY_EPISODE)
    world = world_for_scene(ep.scene_id)
    sim = SimGo2(cfg, world=world, start=Pose2D(float(ep.start_ours[0]), float(ep.start_ours[1]),
                                                float(ep.start_yaw)))
    return sim, ep


def _loop(cfg, robot, instruction, run_dir, hints, **kw):
    stack = RobotStack(robot, cfg)
    recorder = RunRecorder(run_dir, cfg)
    client = make_client(cfg.mllm, run_dir, offline=OfflineStandIn(OfflineMllm()))  # as a run wires it
    return Talk2EscapeLoop(cfg, stack, instruction, AlignedEstimate(stack), hints, client, recorder, **kw), recorder


def test_loop_module_imports_nothing_from_the_simulator():
    tree = ast.parse(LOOP_PY.read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert names and not [m for m in names if m.startswith("talk2escape.sim") or m.startswith("mujoco")]
    # nor does anything it imports, transitively
    code = ("import sys, talk2escape.mission.loop; "
            "print([m for m in sys.modules if m.startswith(('talk2escape.sim', 'talk2escape.sim.robot', 'mujoco'))])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


@pytest.fixture(scope="module")
def field_like_run(tmp_path_factory):
    """Repeat trigger firing at every step (n = 1: the current pose counts itself), no goal."""
    cfg = RunConfig().with_overrides({"navigation.max_steps": 2, "dialogue.trigger": "repeat",
                                      "dialogue.repeat_count": 1})
    sim, ep = _sim_robot(cfg)
    robot = RobotOnly(sim)
    assert isinstance(robot, Robot) and not hasattr(robot, "ground_truth")
    run_dir = tmp_path_factory.mktemp("field_like")
    hints = ScriptedHints("The wardrobe is straight ahead of you, about three metres.")
    loop, recorder = _loop(cfg, robot, ep.text, run_dir, hints, goal_distance=None)
    start = sim.ground_truth().pos[:2].copy()
    out = loop.run()
    metrics = loop.summary(out)
    recorder.finish(metrics, out.estimate, out.waypoints, out.trigger_points)
    end = sim.ground_truth().pos[:2].copy()
    sim.close()
    return out, metrics, run_dir, hints, robot, start, end


def test_loop_runs_with_a_hint_source_and_no_goal(field_like_run):
    out, metrics, run_dir, hints, robot, start, end = field_like_run
    assert out.exit_reason in ("stop_called", "max_steps") and not out.fell
    assert 1 <= len(out.steps) <= 2 and metrics["steps"] == len(out.steps)
    # the monitor fired at every step and the hint source was asked, with the four views
    assert out.interventions == len(out.steps) == len(hints.asked)
    assert all(n == 4 and q for _, q, n in hints.asked)
    assert [s.exchange["hint"] for s in out.steps] == [hints.text] * len(out.steps)
    assert all(s.pose_gt_world is None for s in out.steps)
    # the robot walked under its own control loop (measured in the simulator's truth, outside the loop)
    assert robot.commands > 500
    if out.steps[0].waypoint is not None:
        assert np.linalg.norm(end - start) > 0.3


def test_field_run_folder_has_the_estimate_only(field_like_run):
    out, metrics, run_dir, hints, *_ = field_like_run
    for name in ("config.yaml", "metrics.json", "transcript.jsonl", "map.png", "trajectory.npz", "log.mcap"):
        assert (run_dir / name).exists(), name
    saved = json.loads((run_dir / "metrics.json").read_text())
    assert saved["exit_reason"] == out.exit_reason and saved["count"] == len(out.steps)
    traj = np.load(run_dir / "trajectory.npz")
    assert "ground_truth" not in traj.files and traj["estimate"].shape[1] == 4 and len(traj["estimate"]) > 10
    records = [json.loads(line) for line in (run_dir / "transcript.jsonl").read_text().splitlines()]
    assert len(records) == len(out.steps)
    assert all("pose_gt_world" not in r and r["exchange"]["source"] == "scripted" for r in records)
    # the hint reached the navigation prompt of the same step, in the Navigation Assistance block
    texts = [b["text"] for b in records[0]["prompt"]["blocks"] if b["type"] == "text"]
    assert any("Navigation Assistance" in t and hints.text in t for t in texts)
    import cv2

    img = cv2.imread(str(run_dir / "map.png"))
    assert img is not None and img.shape[0] > 100 and img.shape[1] > 100
    from mcap.reader import make_reader

    with open(run_dir / "log.mcap", "rb") as f:
        topics = {ch.topic for _, ch, _ in make_reader(f).iter_messages()}
    assert "/pose/estimate" in topics and "/pose/ground_truth" not in topics


class _NoRobot:
    """A robot that must not be touched: the refusal has to come before anything moves."""

    dt = 0.002

    def __getattr__(self, name):
        raise AssertionError(f"the robot was used ({name}) before the refusal")


@pytest.mark.parametrize("trigger", ["deviation", "hybrid"])
def test_goal_triggers_are_refused_without_a_goal_before_anything_moves(trigger, tmp_path):
    cfg = RunConfig().with_overrides({"dialogue.trigger": trigger})
    with pytest.raises(GoalRequired, match=f"the {trigger} trigger .* no goal.*--goal"):
        _loop(cfg, _NoRobot(), "go", tmp_path, ScriptedHints("x"), goal_distance=None)


def test_ground_truth_pose_source_is_refused_without_ground_truth(tmp_path):
    cfg = RunConfig().with_overrides({"dialogue.trigger": "repeat", "dialogue.pose_source": "ground_truth"})
    with pytest.raises(ValueError, match="pose_source=ground_truth needs ground truth"):
        _loop(cfg, _NoRobot(), "go", tmp_path, ScriptedHints("x"))


class DriverSafetyStop(RuntimeError):
    """Like UnitreeGo2's SafetyStop: raised by the robot itself (its step), not by a hook."""


class TrippingRobot(RobotOnly):
    def __init__(self, robot, deadline: float):
        super().__init__(robot)
        self.deadline = deadline

    def step(self):
        if self.time > self.deadline:
            raise DriverSafetyStop("stale rt/lowstate for 50 ms: damping")
        super().step()


@pytest.mark.parametrize("who", ["tick_hook", "robot"])
def test_a_stop_ends_the_run_during_the_sweep_with_its_reason(who, tmp_path):
    """The field watchdog stops the run either as a tick hook raising LoopStop (hooks also run while
    the servo sweeps, when the capture steps the robot itself) or inside the driver (an exception type
    named in stop_on); either way the run ends with the message as its exit reason, and the outcome
    and the run folder survive."""
    cfg = RunConfig().with_overrides({"navigation.max_steps": 3, "dialogue.trigger": "repeat"})
    sim, ep = _sim_robot(cfg)
    deadline = cfg.navigation.settle_s + 0.3  # inside the first sweep, before any MLLM call

    def watchdog(t: float) -> None:
        if t > deadline:
            raise LoopStop("stale rt/lowstate for 50 ms: damping")

    if who == "tick_hook":
        loop, recorder = _loop(cfg, RobotOnly(sim), ep.text, tmp_path, ScriptedHints("x"), tick_hooks=[watchdog])
    else:
        loop, recorder = _loop(cfg, TrippingRobot(sim, deadline), ep.text, tmp_path, ScriptedHints("x"),
                               stop_on=(DriverSafetyStop,))
    out = loop.run()
    sim.close()
    assert out.exit_reason == "stale rt/lowstate for 50 ms: damping" and out.stopped_by is not None
    assert out.steps == [] and out.mllm_calls == 0
    assert deadline < out.time_s < deadline + 0.01  # stopped at the first tick past the deadline
    recorder.finish(loop.summary(out), out.estimate, out.waypoints, out.trigger_points)
    assert json.loads((tmp_path / "metrics.json").read_text())["exit_reason"] == out.exit_reason


def test_an_exception_not_named_in_stop_on_propagates(tmp_path):
    cfg = RunConfig().with_overrides({"navigation.max_steps": 1, "dialogue.trigger": "repeat"})
    sim, ep = _sim_robot(cfg)
    loop, _ = _loop(cfg, TrippingRobot(sim, 0.05), ep.text, tmp_path, ScriptedHints("x"))
    with pytest.raises(DriverSafetyStop):
        loop.run()
    sim.close()


def test_stop_flag_raises_the_first_requested_reason_at_the_next_tick():
    flag = StopFlag()
    flag(0.0)  # nothing asked: no stop
    flag.request("SIGINT: damping, sitting down")
    flag.request("SIGTERM")  # a second cause does not overwrite the first
    with pytest.raises(LoopStop) as err:
        flag(0.002)
    assert err.value.reason == "SIGINT: damping, sitting down"


class _FixedQuestion:
    """Stands in for the translator (its own tests are in test_translator.py): the time is the point here."""

    def ask(self, views, kind, reason=""):
        class Q:
            question, source = "Which way to the wardrobe?", "template"
        return Q()


def _pipe_human(delay_s: float, text: str):
    import io
    import os
    import threading

    from talk2escape.dialogue.hints import HumanHintSource
    from talk2escape.dialogue.human import HumanChannel

    r, w = os.pipe()
    rf, wf = os.fdopen(r, "r"), os.fdopen(w, "w")

    def answer_later():
        import time

        time.sleep(delay_s)
        wf.write(text + "\n")
        wf.flush()

    start = threading.Thread(target=answer_later, daemon=True).start  # the person starts thinking
    return HumanHintSource(HumanChannel(rf, io.StringIO(), timeout_s=10.0)), start, (rf, wf)


@pytest.mark.parametrize("realtime", [False, True])
def test_a_persons_thinking_time_in_simulated_and_in_real_time(realtime, tmp_path):
    """Simulation: the robot stands still in simulated time while the person thinks and then pays the
    latency standing. Real time: the control loop keeps ticking while the person thinks (a real Go2
    would fall otherwise) and nothing is charged again."""
    from talk2escape.dialogue.triggers import TriggerDecision

    cfg = RunConfig().with_overrides({"dialogue.trigger": "repeat"})
    sim, ep = _sim_robot(cfg)
    hints, person_starts, files = _pipe_human(1.0, "turn left at the door")
    seen: list[float] = []
    asked = hints.hint
    hints.hint = lambda *a: (seen.append(sim.time), asked(*a), seen.append(sim.time))[1]
    loop, recorder = _loop(cfg, RobotOnly(sim), ep.text, tmp_path, hints, realtime=realtime)
    loop.translator = _FixedQuestion()
    for _ in range(300):  # past the first depth frames (the renderer starts on the first one)
        loop._tick()
    t0 = sim.time
    person_starts()
    ex = loop.consult(0, [], TriggerDecision(True, "visited 3 times", "repeat", "repeat"))
    t1 = sim.time
    sim.close()
    for f in files:
        f.close()
    assert ex["hint"] == "turn left at the door" and ex["source"] == "human" and ex["latency_s"] >= 0.9
    during = seen[1] - seen[0]
    if realtime:
        # ticks ran while the answer was pending (how many depends on how fast this machine simulates:
        # the ticks only never run ahead of the wall clock)
        assert during >= 5 * sim.dt
        assert t1 - t0 <= ex["latency_s"] + 0.05  # ... and are not paid twice
    else:
        assert during == 0.0  # simulated time stood still while the person thought
        assert abs((t1 - t0) - ex["latency_s"]) <= 2 * sim.dt  # then the latency was paid, standing
    assert loop.trigger_points and len(loop.dialogue.exchanges) == 1
