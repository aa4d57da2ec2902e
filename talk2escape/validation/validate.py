"""``t2e validate``: where the simulator under a configuration and a logged robot run disagree, and by how much.

Open loop (:func:`open_loop`): the run's logged commands replayed in windows (``validation/replay.py``); joint
position and velocity RMSE per joint, the trunk's rate and attitude RMSE, foot-contact agreement.

Closed loop (:func:`closed_loop`): the run's episode re-run in simulation under the configuration (same episode,
seeds and MLLM answers: the run's configuration, its MLLM cache where it has one), then both runs compared:
trajectory APE and RPE (``evo``, the odometry/SLAM field's package: positions associated by time, no alignment,
since both share the episode's start frame), nDTW between the two paths, the odometry drift of each, the two
trigger timelines, and SR / NE / SPL / Count measured vs predicted.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.validation.log import LogError, read_robot_log
from talk2escape.navigation.mllm.cache import RUN_CACHE_FILE
from talk2escape.validation.replay import Replay, open_loop_errors


class ValidationError(ValueError):
    """A run folder that cannot be validated (the message names the file and what is missing)."""


def open_loop(run_dir: Path, cfg: RunConfig) -> tuple[dict, Replay, dict]:
    """Open-loop errors of ``run_dir``'s low-level log under ``cfg``; also the replay and its simulation."""
    log = read_robot_log(run_dir)
    rep = Replay(log, cfg, gyro_bias=np.asarray(cfg.robot.imu_gyro_bias_rad_s, float))
    sim = rep.run({})  # the configuration's robot
    return open_loop_errors(rep, sim), rep, sim


def _trajectory(path: Path, key: str):
    with np.load(path) as z:
        return z[key] if key in z.files else None


def _evo_errors(measured: np.ndarray, simulated: np.ndarray) -> dict:
    """APE (translation, m) and RPE (translation per 1 m travelled) of ``simulated`` against ``measured``
    (rows t, x, y, yaw), associated by time."""
    from evo.core import metrics, sync
    from evo.core.trajectory import PoseTrajectory3D

    def traj(a):
        xyz = np.c_[a[:, 1], a[:, 2], np.zeros(len(a))]
        quat = np.c_[np.cos(a[:, 3] / 2), np.zeros(len(a)), np.zeros(len(a)), np.sin(a[:, 3] / 2)]  # w x y z
        return PoseTrajectory3D(positions_xyz=xyz, orientations_quat_wxyz=quat, timestamps=a[:, 0])

    ref, est = sync.associate_trajectories(traj(measured), traj(simulated), max_diff=0.6)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    out = {"ape_m": {k: round(float(v), 3) for k, v in ape.get_all_statistics().items()},
           "associated_poses": int(ref.num_poses)}
    try:
        rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=1.0, delta_unit=metrics.Unit.meters,
                          all_pairs=False)
        rpe.process_data((ref, est))
        out["rpe_m_per_m"] = {k: round(float(v), 3) for k, v in rpe.get_all_statistics().items()}
    except Exception as exc:  # noqa: BLE001 - evo refuses trajectories shorter than its delta
        out["rpe_m_per_m"] = f"not computed: {exc}"
    return out


def _timeline(run_dir: Path) -> list[dict]:
    """The run's triggers in order: step, time, kind."""
    events = []
    path = run_dir / "transcript.jsonl"
    if not path.exists():
        return events
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        trig = rec.get("trigger") or {}
        if trig.get("kind"):
            events.append({"step": rec.get("step"), "t": rec.get("t", rec.get("time")), "kind": trig.get("kind")})
    return events


def closed_loop(run_dir: Path, cfg: RunConfig, out: Path, episode_id: str | None = None, data: Path | None = None,
                progress=None, measured_metrics: dict | None = None, measured_path: np.ndarray | None = None,
                replay_decisions: bool = True) -> dict:
    """Re-run ``run_dir``'s episode in simulation under ``cfg`` and compare the two runs. ``measured_metrics`` and
    ``measured_path`` (rows t, x, y, yaw in the episode's frame) replace the run's own where a campaign measured them
    from outside (the bridge's truth for a deployment).

    ``replay_decisions``: where the run recorded its MLLM calls, the re-run gets the same answers in the same order
    (``mllm.replay_order: sequence``) instead of asking afresh, and makes the same moves (``navigation.
    replay_moves_from``: each step's recorded waypoint and path, placed relative to where the robot is). A closed
    loop through an MLLM is chaotic: asked afresh, the simulated robot sees slightly other images and picks another
    waypoint, and even the same answer (a point in a view) lands elsewhere on the floor when the robot stands a few
    centimetres off; from there the runs part ways for reasons that have nothing to do with the robot's model. With
    the run's own moves they differ by how the robot walked them and how its odometry drifted, which is what a
    validation measures."""
    from talk2escape.mission.episode import EpisodeRunner
    from talk2escape.mission.map_frame import recorded_moves
    from talk2escape.navigation.episodes import find_episode, load_default_episodes, load_episodes
    from talk2escape.navigation.metrics import ndtw

    metrics_path = run_dir / "metrics.json"
    if not metrics_path.exists():
        raise ValidationError(f"{metrics_path}: no metrics.json (a run that did not finish)")
    measured = {**json.loads(metrics_path.read_text()), **(measured_metrics or {})}
    episode_id = episode_id or measured.get("episode_id")
    if episode_id is None:
        raise ValidationError(f"{metrics_path}: no episode_id (a deployment): give --episode ID, the episode it drove")
    episodes = load_episodes(data) if data else load_default_episodes()
    ep = find_episode(episodes, str(episode_id))
    resim_dir = out / "resimulated"
    decisions = "asked afresh"
    if replay_decisions and (run_dir / RUN_CACHE_FILE).exists():
        update = {"mllm": cfg.mllm.model_copy(update={"backend": "replay", "replay_from": str(run_dir),
                                                      "replay_order": "sequence"})}
        decisions = "the run's answers, replayed in order"
        try:
            recorded_moves(run_dir)
            update["navigation"] = cfg.navigation.model_copy(update={"replay_moves_from": str(run_dir)})
            decisions = "the run's answers and moves, replayed in order"
        except ValueError:
            pass  # a run recorded before steps said where they started: its answers alone
        cfg = cfg.model_copy(update=update)
    runner = EpisodeRunner(cfg, ep, resim_dir, progress=progress)
    predicted = runner.run().metrics
    traj_run = run_dir / "trajectory.npz"
    traj_sim = resim_dir / "trajectory.npz"
    # the robot's path: the simulator's truth where the run has one (a simulated or bridge run), else its estimate
    meas_path = _trajectory(traj_run, "ground_truth") if measured_path is None else measured_path
    meas_kind = "ground_truth"
    if meas_path is None:
        meas_path, meas_kind = _trajectory(traj_run, "estimate"), "estimate"
    sim_path = _trajectory(traj_sim, "ground_truth" if meas_kind == "ground_truth" else "estimate")
    keys = ("sr", "ne", "spl", "count", "falls", "steps", "final_est_error_m")
    table = {k: {"measured": measured.get(k), "predicted": predicted.get(k),
                 "gap": (round(float(predicted[k]) - float(measured[k]), 3)
                         if isinstance(measured.get(k), (int, float)) and isinstance(predicted.get(k), (int, float))
                         else None)} for k in keys}
    return {
        "episode_id": str(episode_id),
        "path_compared": meas_kind,
        "decisions": decisions,
        "trajectory": _evo_errors(meas_path, sim_path),
        "ndtw_between_paths": round(float(ndtw(sim_path[:, 1:3], meas_path[:, 1:3])), 3),
        "odometry_drift_m": {"measured": measured.get("final_est_error_m"),
                             "predicted": predicted.get("final_est_error_m")},
        "triggers": {"measured": _timeline(run_dir), "predicted": _timeline(resim_dir)},
        "metrics": table,
        "resimulated_run": str(resim_dir),
        "_paths": (meas_path, sim_path),
    }


def validate(run_dir: Path, cfg: RunConfig, out: Path, closed: bool = True, episode_id: str | None = None,
             data: Path | None = None, progress=None) -> dict:
    """Both comparisons (each where the run holds what it needs) and ``OUT/validation.json`` +
    ``OUT/report.html``."""
    from talk2escape.validation import report

    run_dir, out = Path(run_dir), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg.save(out)
    result: dict = {"run": str(run_dir)}
    sections = []
    try:
        ol, rep, sim = open_loop(run_dir, cfg)
        result["open_loop"] = ol
        sections += [("Open loop: joint error per joint", report.joint_error_figure({"this configuration": ol})),
                     ("Open loop: measured and simulated joints", report.trace_figure(rep, {"simulated": sim})),
                     ("Open loop: figures", report.json_block(ol))]
    except LogError as exc:
        result["open_loop"] = {"skipped": str(exc)}
    if closed:
        try:
            cl = closed_loop(run_dir, cfg, out, episode_id, data, progress)
            meas_path, sim_path = cl.pop("_paths")
            result["closed_loop"] = cl
            sections += [("Closed loop: both paths", _paths_figure(meas_path, sim_path)),
                         ("Closed loop: figures", report.json_block(cl))]
        except (ValidationError, KeyError, FileNotFoundError) as exc:
            result["closed_loop"] = {"skipped": str(exc).strip("'\"")}
    (out / "validation.json").write_text(json.dumps(result, indent=1, default=str))
    report.write_page(out / "report.html", f"Validation of {run_dir.name}", sections or [("Nothing to compare",
                                                                                            report.json_block(result))])
    return result


def _paths_figure(measured: np.ndarray, simulated: np.ndarray) -> str:
    from talk2escape.validation import report

    fig, ax = report._figure(1, 1, w=6.0, h=6.0)
    a = ax[0, 0]
    a.plot(measured[:, 1], measured[:, 2], "k", lw=2, label="robot run")
    a.plot(simulated[:, 1], simulated[:, 2], "tab:orange", lw=1.5, label="simulated")
    a.plot(measured[0, 1], measured[0, 2], "go", label="start")
    a.set_aspect("equal")
    a.set_xlabel("x, m")
    a.set_ylabel("y, m")
    a.legend(fontsize=8)
    return report._png(fig)
