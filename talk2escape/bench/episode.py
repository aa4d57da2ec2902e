"""``t2e bench episode``: one fixed episode with the field faults, timed by component.

The episode is a normal ``t2e run`` (offline MLLM stand-in, built-in episode 1 by default, the
configured agent and trigger, ``faults=field``, kiss-icp on) with a run folder in a temporary
directory. It reports

* ``real_time_factor``: simulated seconds / wall seconds of ``EpisodeRunner.run`` in one process, and
  ``real_time_factor_cpu``: simulated seconds / CPU seconds of the process (on a shared machine the
  wall figure depends on the other load; the CPU figure much less);
* ``breakdown_s``: exclusive wall time per component (see :class:`~talk2escape.bench.timing.SectionTimer`):
  physics (MuJoCo steps, fault injection), estimator (leg/IMU Kalman filter), mpc (build + OSQP),
  leg_control (swing, stance torques, kinematics, gait), tracker (planner + smoothing + obstacles),
  stack (the rest of the 500 Hz tick: odometry filter input, pose outputs, obstacle clouds),
  odometry_render (depth frames for odometry), odometry_cloud (depth -> base-frame cloud),
  icp (kiss-icp registration + fusion), capture (the four-view sweeps' frames), agent_prompt (prompt
  views, prompt, the MLLM call, waypoint selection), dialogue (monitor, translator, oracle), recording
  (the run folder), runner (ground-truth sampling, fall checks), other (the untimed rest);
  ``breakdown_cpu_s`` (CPU time per component) with ``cpu_breakdown`` only, as it costs a few per cent;
* ``metrics``: the episode's metrics, so a speed-up that changes behaviour shows.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from talk2escape.bench.timing import SectionTimer
from talk2escape.config import RunConfig

DEFAULT_EPISODE = "1"


def instrument(runner, timer: SectionTimer) -> None:
    """Wrap the runner's components with timed sections (bound methods on the live objects)."""
    import talk2escape.mission.loop as loop_mod

    stack, robot, loop = runner.stack, runner.robot, runner.loop
    timer.wrap(robot, "step", "physics")
    timer.wrap(robot, "grab_frame", lambda: "capture" if stack.sweeping else "odometry_render")
    if hasattr(robot, "grab_depth"):
        timer.wrap(robot, "grab_depth", "odometry_render")
    timer.wrap(stack, "control_tick", "stack")
    timer.wrap(stack.loco, "update", "leg_control")
    timer.wrap(stack.loco.estimator, "update", "estimator")
    timer.wrap(stack.loco, "_run_mpc", "mpc")
    for m in ("step", "update_obstacles"):
        timer.wrap(stack.tracker, m, "tracker")
    if stack.odometry is not None:
        for m in ("body_cloud", "cloud_from_frame", "remove_floor"):
            if hasattr(stack.odometry, m):
                timer.wrap(stack.odometry, m, "odometry_cloud")
        timer.wrap(stack.odometry, "update_cloud", "icp")
    timer.wrap(loop, "_tick", "runner")
    timer.wrap(loop, "ask_mllm", "agent_prompt")
    timer.wrap(loop, "build_prompt", "agent_prompt")
    timer.wrap(loop, "consult", "dialogue")
    timer.wrap(loop, "check_monitor", "dialogue")
    for fn in ("waypoint_from_answer", "FreeSpace"):
        timer.wrap(loop_mod, fn, "agent_prompt")
    for m in ("start", "save_views", "log_pose", "transcript", "prompt_record", "finish"):
        timer.wrap(runner.recorder, m, "recording")


def run_episode_bench(cfg: RunConfig, episode_id: str = DEFAULT_EPISODE, data: Path | None = None,
                      out: Path | None = None, progress=None, cpu_breakdown: bool = False,
                      profile: Path | None = None) -> dict:
    """The benchmark (module doc); ``profile``: also run it under cProfile and write the statistics there
    (``.pstats``, for snakeviz or ``python -m pstats``) with the top functions in the result."""
    from talk2escape.navigation.episodes import find_episode, load_default_episodes, load_episodes
    from talk2escape.mission.episode import EpisodeRunner

    episodes = load_episodes(data) if data else load_default_episodes()
    ep = find_episode(episodes, episode_id)
    with tempfile.TemporaryDirectory(prefix="t2e-bench-episode-") as tmp:
        run_dir = Path(out) if out else Path(tmp) / "run"
        timer = SectionTimer(cpu=cpu_breakdown)
        t0 = time.perf_counter()
        runner = EpisodeRunner(cfg, ep, run_dir, progress=progress)
        setup_s = time.perf_counter() - t0
        instrument(runner, timer)
        profiler = None
        if profile is not None:
            import cProfile

            profiler = cProfile.Profile()
        t0, c0 = time.perf_counter(), time.process_time()
        if profiler is not None:
            profiler.enable()
        outcome = runner.run()
        if profiler is not None:
            profiler.disable()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    m = dict(outcome.metrics)
    m.pop("run_dir", None)
    sim_s = float(runner.robot.time)
    breakdown = timer.report(wall)
    odo = runner.stack.odometry
    p50 = odo.stats.icp_ms_p50() if odo is not None else None
    return {
        "episode": ep.episode_id, "faults": cfg.faults.preset, "agent": cfg.navigation.agent,
        "trigger": cfg.dialogue.trigger, "depth_odometry": cfg.navigation.depth_odometry,
        "sim_time_s": round(sim_s, 2), "wall_time_s": round(wall, 2), "setup_s": round(setup_s, 2),
        "cpu_time_s": round(cpu, 2),
        "real_time_factor": round(sim_s / wall, 3) if wall > 0 else None,
        # simulated s per CPU s of this process: what the wall-clock factor would be on an unshared core
        "real_time_factor_cpu": round(sim_s / cpu, 3) if cpu > 0 else None,
        "breakdown_s": breakdown,
        "breakdown_pct": {k: round(100.0 * v / wall, 1) for k, v in breakdown.items()} if wall > 0 else {},
        **({"breakdown_cpu_s": timer.report(cpu, cpu=True)} if cpu_breakdown else {}),
        "calls": dict(sorted(timer.calls.items())),
        "odometry": None if odo is None else {
            "frames": odo.stats.frames, "fused": odo.stats.fused, "degenerate": odo.stats.degenerate,
            "map_resets": odo.stats.map_resets, "icp_ms_p50": round(p50, 2) if p50 is not None else None},
        "metrics": m,
        **({"profile": _profile_summary(profiler, Path(profile))} if profiler is not None else {}),
    }


def _profile_summary(profiler, path: Path, top: int = 25) -> dict:
    """Write the cProfile statistics to ``path``; the functions with the most own time and the most time
    inside them (cumulative), as (function, calls, seconds)."""
    import pstats

    path.parent.mkdir(parents=True, exist_ok=True)
    profiler.dump_stats(str(path))
    st = pstats.Stats(str(path))

    def name(key) -> str:
        file, line, func = key
        short = file.split("site-packages/")[-1].split("talk2escape/")[-1]
        return f"{short}:{line}({func})"

    rows = [(name(k), v[1], v[2], v[3]) for k, v in st.stats.items()]  # (name, calls, tottime, cumtime)
    by_own = sorted(rows, key=lambda r: -r[2])[:top]
    by_cum = sorted(rows, key=lambda r: -r[3])[:top]
    return {"file": str(path),
            "own_time_s": [[n, c, round(t, 3)] for n, c, t, _ in by_own],
            "cumulative_s": [[n, c, round(t, 3)] for n, c, _, t in by_cum]}
