"""A validation campaign: episodes driven by ``t2e deploy`` against a reality bridge, each re-simulated under the
nominal and the calibrated configuration; one table of predicted vs measured SR, NE, Count, falls and drift.

Per episode, in processes of their own: ``t2e sim serve --episode ID --reality R`` (the robot at the episode's
start in its house; the reality stays in that process), a recorder of the bridge's ground-truth topic (the
motion capture of a field trial: the measured path, NE and SR come from it), and ``t2e deploy`` with the episode's
instruction and its goal in the robot's start frame (oracle hints from the deployment's own estimate). Then
:func:`~talk2escape.validation.validate.closed_loop` re-runs the episode in simulation with the deployment's
configuration and the nominal, then the calibrated, robot. A finished episode leaves ``episode.json`` and is not
run again when the campaign is started again (a killed campaign resumes).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from talk2escape.config import RunConfig, load_config
from talk2escape.sim.bridge_process import BridgeProcess, stop_process

DEPLOYMENT_FILE = "deployment.json"  # marks a campaign folder whose episodes were deployed against a bridge
# a two-core machine runs the bridge, the controller and the navigation at once: camera at 2 Hz, leg odometry,
# gentle speeds, lockstep for a late answer (as the deployment tests do)
BRIDGE_SETS = ["--set", "bridge.frame_rate_hz=2", "--set", "bridge.lockstep_wait_s=0.1"]
DEPLOY_SETS = ["--set", "navigation.depth_odometry=false", "--set", "tracker.max_vx=0.4", "--set",
               "tracker.max_wz=0.6", "--set", "navigation.step_timeout_s=30"]


def _start(cmd: list[str]) -> subprocess.Popen:
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                            env=env)


def goal_in_start_frame(goal_xy, start_xy, start_yaw: float) -> tuple[float, float]:
    d = np.asarray(goal_xy, float)[:2] - np.asarray(start_xy, float)[:2]
    c, s = np.cos(start_yaw), np.sin(start_yaw)
    return float(c * d[0] + s * d[1]), float(-s * d[0] + c * d[1])


def falls_in_truth(truth_rows: list[dict], t_from: float, t_to: float) -> int:
    """Falls the bridge's truth shows between ``t_from`` and ``t_to`` (the mission: a deployment lies down and
    stands up around it), by the simulator's own rule (trunk below ``FALL_HEIGHT`` or tilted past ``FALL_ANGLE``),
    so that measured and re-simulated falls are counted alike: each time the robot goes down counts once."""
    from talk2escape.mission.episode import FALL_ANGLE, FALL_HEIGHT

    falls, down_before = 0, False
    for r in truth_rows:
        if not t_from <= r["t"] <= t_to:
            continue
        down = r["pos"][2] < FALL_HEIGHT or abs(r["rpy"][0]) > FALL_ANGLE or abs(r["rpy"][1]) > FALL_ANGLE
        falls += down and not down_before
        down_before = down
    return int(falls)


def measure_deployment(truth_rows: list[dict], run_dir: Path, ep) -> tuple[dict, np.ndarray]:
    """The deployment's VLN-CE metrics (NE, OSR, SR, SPL, nDTW, SDTW, Count, Rate), falls and odometry drift from
    the bridge's truth and the house's geodesic map, as a simulated episode's are computed; its path (t, x, y, yaw)
    in the world. The deployment's own fall count (from its estimate's tilt) stays beside it as ``falls_seen``."""
    from talk2escape.navigation.metrics import episode_metrics
    from talk2escape.sim.worlds import world_for_scene

    if not truth_rows:
        raise RuntimeError("no ground truth arrived from the bridge")
    path = np.array([[r["t"], r["pos"][0], r["pos"][1], r["rpy"][2]] for r in truth_rows])
    deployed = json.loads((run_dir / "metrics.json").read_text())
    with np.load(run_dir / "trajectory.npz") as z:
        est = z["estimate"]
    # the mission's span in the bridge's clock: the estimate is stamped with the robot's ticks
    mission = (float(est[0, 0]), float(est[-1, 0])) if len(est) else (path[0, 0], path[-1, 0])
    walked = path[(path[:, 0] >= mission[0]) & (path[:, 0] <= mission[1])]
    walked = walked if len(walked) else path[-1:]
    start_xy, start_yaw, goal = ep.start_ours[:2], float(ep.start_yaw), np.asarray(ep.goal_ours[:2], float)
    geodesic = world_for_scene(ep.scene_id).geodesic()
    stopped = bool(deployed.get("stop_called"))
    m = episode_metrics(np.vstack([walked[:, 1:3], path[-1, 1:3]]), ep.reference_path_ours[:, :2], goal,
                        lambda q: geodesic.distance_from_anywhere(q[:2], goal), d0=ep.geodesic_distance,
                        stop_called=stopped, interventions=int(deployed.get("count") or 0),
                        reasoning_steps=int(deployed.get("steps") or 0)).as_dict()
    c, s = np.cos(start_yaw), np.sin(start_yaw)
    est_world = np.asarray(start_xy, float)[:2] + np.array([[c, -s], [s, c]]) @ est[-1, 1:3] if len(est) else path[-1, 1:3]
    return ({"episode_id": str(ep.episode_id), "scene_id": ep.scene_id, "status": "ok",
             "ne": round(m["ne"], 3), "osr": m["osr"], "sr": float(m["sr"]), "spl": round(m["spl"], 4),
             "ndtw": round(m["ndtw"], 4), "sdtw": round(m["sdtw"], 4), "tl": round(m["tl"], 3),
             "count": deployed.get("count"), "rate": round(m["rate"], 4),
             "falls": falls_in_truth(truth_rows, *mission), "falls_seen": deployed.get("falls", 0),
             "steps": deployed.get("steps"), "stop_called": stopped,
             "final_est_error_m": round(float(np.linalg.norm(est_world - path[-1, 1:3])), 3),
             "agent": deployed.get("agent"), "trigger": deployed.get("trigger")}, path)


def run_episode(ep, reality: str, configs: dict[str, RunConfig], out: Path, domain: int, max_steps: int,
                progress, navigation: tuple[str, ...] = ("--trigger", "deviation")) -> dict:
    """One episode (module doc); ``navigation``: the deployment's agent and trigger options."""
    from talk2escape.sim.truth_log import read
    from talk2escape.validation.validate import closed_loop

    py = sys.executable
    out.mkdir(parents=True, exist_ok=True)
    run_dir = out / "deploy"
    start_xy, start_yaw = ep.start_ours[:2], float(ep.start_yaw)
    truth_file = out / "truth.jsonl"
    deployed = out / "deployed.json"  # written once the deployment and its truth are complete
    if deployed.exists():
        progress(f"episode {ep.episode_id}: deployed before, kept")
        deploy_exit = json.loads(deployed.read_text())["deploy_exit"]
    else:
        gx, gy = goal_in_start_frame(ep.goal_ours, start_xy, start_yaw)
        progress(f"episode {ep.episode_id}: bridge with the reality, deploy to the goal at ({gx:.1f}, {gy:.1f}) m")
        bridge = BridgeProcess(domain, ["--episode", str(ep.episode_id), "--reality", reality, *BRIDGE_SETS])
        recorder = _start([py, "-m", "talk2escape.sim.truth_log", str(domain), str(truth_file)])
        try:
            deploy = subprocess.run([py, "-m", "talk2escape.cli.main", "deploy", "--network", "lo", "--domain-id",
                                     str(domain), "--instruction", ep.text, "--goal", f"{gx:.3f},{gy:.3f}", "--hints",
                                     "oracle", "--mllm", "offline", *navigation, "--max-steps",
                                     str(max_steps), "--out", str(run_dir), "--json", *DEPLOY_SETS],
                                    capture_output=True, text=True, timeout=max_steps * 120 + 300,
                                    env=dict(os.environ))
        finally:
            stop_process(recorder, signal.SIGTERM)
            bridge.stop()
        if not (run_dir / "metrics.json").exists():
            raise RuntimeError(f"t2e deploy exited {deploy.returncode} without metrics: {deploy.stderr[-1500:]}")
        deploy_exit = deploy.returncode
        deployed.write_text(json.dumps({"deploy_exit": deploy_exit, "reality": reality}))
    measured, path = measure_deployment(read(truth_file), run_dir, ep)
    # the episode as a campaign's: t2e report reads a deployment campaign's folder like a simulated one's
    (out / "metrics.json").write_text(json.dumps(measured, indent=1))
    result = {"episode_id": str(ep.episode_id), "deploy_exit": deploy_exit, "measured": measured}
    for label, cfg in configs.items():
        progress(f"episode {ep.episode_id}: re-simulated under the {label} configuration")
        shutil.rmtree(out / label, ignore_errors=True)  # a re-simulation starts from an empty folder
        run_cfg = RunConfig.load(run_dir / "config.yaml")
        sim_cfg = run_cfg.model_copy(update={"robot": cfg.robot})
        cl = closed_loop(run_dir, sim_cfg, out / label, str(ep.episode_id), measured_metrics=measured,
                         measured_path=path)
        cl.pop("_paths", None)
        result[label] = cl
    (out / "episode.json").write_text(json.dumps(result, indent=1, default=str))
    return result


def campaign_table(results: list[dict], labels: tuple[str, ...]) -> dict:
    """Mean measured and predicted SR, NE, Count, falls and drift, and the gap (predicted - measured) per label."""
    keys = ("sr", "ne", "count", "falls", "final_est_error_m")
    table = {}
    for k in keys:
        meas = [r["measured"].get(k) for r in results if isinstance(r["measured"].get(k), (int, float))]
        row = {"measured": round(float(np.mean(meas)), 3) if meas else None}
        for label in labels:
            pred = [r[label]["metrics"][k]["predicted"] for r in results
                    if isinstance(r[label]["metrics"][k]["predicted"], (int, float))]
            row[label] = round(float(np.mean(pred)), 3) if pred else None
            gaps = [abs(r[label]["metrics"][k]["predicted"] - r["measured"][k]) for r in results
                    if isinstance(r[label]["metrics"][k]["predicted"], (int, float))
                    and isinstance(r["measured"].get(k), (int, float))]
            row[f"{label}_abs_gap"] = round(float(np.mean(gaps)), 3) if gaps else None
        table[k] = row
    return table


def run_campaign(reality: str, episodes: list[str], calibrated: Path | None, out: Path, domain: int = 221,
                 max_steps: int = 12, data: Path | None = None, progress=None, resimulate: bool = False,
                 agent: str | None = None, trigger: str = "deviation") -> dict:
    """The campaign (module doc). A finished episode is kept; with ``resimulate``, only its deployment is, and
    its re-simulations run again (under a new calibrated robot, say). Without ``calibrated`` the episodes are
    deployed and measured only: a deployment campaign, whose folder ``t2e report`` reads as a campaign's (its
    deploy-side table). ``agent`` and ``trigger``: the deployment's (the agent of the built-in configuration
    unless given)."""
    from talk2escape.navigation.episodes import find_episode, load_default_episodes, load_episodes

    say = progress or (lambda msg: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    configs = {"nominal": RunConfig(), "calibrated": load_config(calibrated)} if calibrated is not None else {}
    navigation = ("--trigger", trigger, *(("--agent", agent) if agent else ()))
    dataset = load_episodes(data) if data else load_default_episodes()
    results = []
    for ep_id in episodes:
        ep = find_episode(dataset, str(ep_id))
        ep_dir = out / f"ep{ep.episode_id}"
        done = ep_dir / "episode.json"
        if done.exists() and not resimulate:
            say(f"episode {ep.episode_id}: done before, kept")
            results.append(json.loads(done.read_text()))
            continue
        results.append(run_episode(ep, reality, configs, ep_dir, domain, max_steps, say, navigation))
    first = out / f"ep{results[0]['episode_id']}" / "deploy" / "config.yaml" if results else None
    if first is not None and first.exists() and not (out / "config.yaml").exists():
        shutil.copy(first, out / "config.yaml")  # the campaign's condition, as t2e report reads it
        (out / DEPLOYMENT_FILE).write_text(json.dumps({"reality": reality, "max_steps": max_steps}))
    summary = {"reality": reality, "calibrated": None if calibrated is None else str(calibrated), "episodes": [r["episode_id"] for r in results],
               "table": campaign_table(results, tuple(configs)),
               "per_episode": [{"episode_id": r["episode_id"], "measured": r["measured"],
                                **{label: {k: v["predicted"] for k, v in r[label]["metrics"].items()}
                                   for label in configs}} for r in results]}
    (out / "campaign.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary
