"""``t2e bench sysid``: the identification chain on loopback against a reality it never reads until the end.

1. ``t2e sim serve --reality R --reality-out truth.yaml`` (a process of its own: the reality lives there), in
   lockstep (each physics step waits up to ``LOCKSTEP_WAIT_S`` for the answer to the last state), so that the
   latency identified is the reality's and not this machine's scheduling;
2. ``t2e sysid collect`` twice, in processes of their own, over DDS: the fit log (``--seconds``) and a held-out
   log (a plan of another length, so other multisine timings); an ``out`` folder that already holds both (a run
   stopped during the fit) is fitted again without collecting;
3. the fit on the first log (this process, reading only the logs);
4. the held-out log replayed open loop under the nominal and the calibrated model: joint-position RMSE;
5. only then the truth file is read, for the table: per parameter truth, estimate, interval, error, whether the
   interval holds the truth, and the share of identified parameters whose interval does (``coverage``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from talk2escape.sim.bridge_process import BridgeProcess
from talk2escape.config import RunConfig, per_motor

# the goals the benchmark checks each estimate against (absolute, or relative with "rel")
TOLERANCE = {"motor_strength": ("rel", 0.05), "command_latency_s": ("abs", 0.002), "payload_mass_kg": ("abs", 0.3),
             "joint_damping": ("rel", 0.30), "joint_frictionloss": ("rel", 0.30)}


LOCKSTEP_WAIT_S = 0.02  # s a bridge step may wait for the collector's answer (well under the 50 ms link watchdog)


class SysidBenchError(RuntimeError):
    """A step of the chain failed; the message says which and why."""


COLLECT_ATTEMPTS = 2  # a collection the watchdog stopped (a stale link on a loaded machine) is run once more


def _collect_once(domain: int, out: Path, seconds: float, timeout: float) -> tuple[dict | None, str]:
    cmd = [sys.executable, "-m", "talk2escape.cli.main", "sysid", "collect", "--network", "lo", "--domain-id",
           str(domain), "--out", str(out), "--seconds", str(seconds)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=dict(os.environ))
    except subprocess.TimeoutExpired:
        return None, f"t2e sysid collect ({out.name}) did not finish within {timeout:.0f} s"
    outcome = json.loads((out / "collect.json").read_text()) if (out / "collect.json").exists() else None
    if p.returncode == 0 and outcome is not None:
        return outcome, ""
    why = (outcome or {}).get("stopped") or (p.stderr.strip().splitlines() or ["no output"])[-1]
    return None, f"t2e sysid collect ({out.name}) exited {p.returncode}: {why}"


def _collect(domain: int, out: Path, seconds: float, timeout: float) -> dict:
    """One log over DDS; a collection that stopped short is run again (``COLLECT_ATTEMPTS``), and the outcome
    says how many attempts it took."""
    failures = []
    for _ in range(COLLECT_ATTEMPTS):
        outcome, why = _collect_once(domain, out, seconds, timeout)
        if outcome is not None:
            outcome = {**outcome, "attempts": len(failures) + 1, "earlier_attempts_stopped": failures}
            (out / "collect.json").write_text(json.dumps(outcome, indent=1, default=str))  # kept for a re-fit
            return outcome
        failures.append(why)
    raise SysidBenchError("; ".join(failures))


def _compare(name: str, truth, est: dict) -> list[dict]:
    """Rows of (element, truth, estimate, interval, error, within tolerance, interval holds truth)."""
    value, lo, hi = (np.atleast_1d(np.asarray(est[k], float)) for k in ("value", "ci_low", "ci_high"))
    t = np.asarray(per_motor(truth) if name == "motor_strength" else truth, float)
    t = np.broadcast_to(np.atleast_1d(t), value.shape) if t.size in (1, value.size) else np.full(value.shape, t.mean())
    rows = []
    kind, tol = TOLERANCE.get(name, (None, None))
    for i in range(value.size):
        err = float(value[i] - t[i])
        ok = None if kind is None else bool(abs(err) <= (tol * abs(t[i]) if kind == "rel" else tol))
        rows.append({"truth": round(float(t[i]), 6), "estimate": round(float(value[i]), 6),
                     "interval": [round(float(lo[i]), 6), round(float(hi[i]), 6)], "error": round(err, 6),
                     "within_goal": ok, "interval_holds_truth": bool(lo[i] - 1e-9 <= t[i] <= hi[i] + 1e-9)})
    return rows


def run_sysid_bench(reality: str = "random:1", seconds: float = 60.0, heldout_seconds: float = 40.0,
                    domain: int = 213, workers: int = 2, out: Path | None = None, window_stride: int = 1) -> dict:
    from talk2escape.validation.identify import NOT_IDENTIFIED, fit, write_fit_outputs
    from talk2escape.validation.log import read_robot_log
    from talk2escape.validation.replay import Replay, ReplayConfig, open_loop_errors

    work = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="t2e_bench_sysid_"))
    work.mkdir(parents=True, exist_ok=True)
    truth_path = work / "truth.yaml"
    t0 = time.monotonic()
    # lockstep: the simulated robot waits for each answer, so the latency it shows is the reality's own and not
    # this machine's scheduling (on a real robot the identified latency includes the transport; docs/validation.md)
    collected = [work / name / "collect.json" for name in ("fit_log", "heldout_log")]
    if truth_path.exists() and all(p.exists() for p in collected) and (work / "bridge.json").exists():
        # a folder that holds both logs already (a run stopped during the fit): fit them again, collect nothing
        collect_fit, collect_held = (json.loads(p.read_text()) for p in collected)
        bridge_stats = json.loads((work / "bridge.json").read_text())
    else:
        # with the payload (its servo is swept), its camera at 1 Hz: the frames are not used and cost the cores
        bridge = BridgeProcess(domain, ["--world", "empty", "--reality", reality, "--reality-out", str(truth_path),
                                        "--set", f"bridge.lockstep_wait_s={LOCKSTEP_WAIT_S}",
                                        "--set", "bridge.frame_rate_hz=1"])
        try:
            collect_fit = _collect(domain, work / "fit_log", seconds, timeout=seconds * 4 + 120)
            collect_held = _collect(domain, work / "heldout_log", heldout_seconds, timeout=heldout_seconds * 4 + 120)
        finally:
            bridge_stats = bridge.stop()
        (work / "bridge.json").write_text(json.dumps(bridge_stats, default=str))
    collect_wall = time.monotonic() - t0
    cfg = RunConfig()
    fit_log = read_robot_log(work / "fit_log")
    result = fit([fit_log], cfg, replay_config=ReplayConfig(align_commands=True, window_stride=window_stride),
                 workers=workers)
    write_fit_outputs(result, [fit_log], cfg, work / "fit", [str(work / "fit_log")])
    # the held-out log under the nominal and the calibrated model (the bias each model knows)
    held = read_robot_log(work / "heldout_log")
    fitted = {k: p["value"] for k, p in result.params.items() if k != "imu_gyro_bias_rad_s"}
    # (the simulator's own prediction: each model's constant latency, not the log's command alignment)
    rep_nom = Replay(held, cfg)
    nominal_err = open_loop_errors(rep_nom, rep_nom.run({}))
    rep_cal = Replay(held, cfg, gyro_bias=np.asarray(result.params["imu_gyro_bias_rad_s"]["value"]))
    calibrated_err = open_loop_errors(rep_cal, rep_cal.run(fitted))
    # only now: the truth
    truth = yaml.safe_load(truth_path.read_text()) or {}
    nominal_robot = cfg.robot.model_dump(mode="json")
    params, held_count, total = {}, 0, 0
    for name, est in result.params.items():
        t = truth.get(name, nominal_robot.get(name))
        rows = _compare(name, t, est)
        params[name] = rows if len(rows) > 1 else rows[0]
        finite = [r for r in rows if np.isfinite(r["interval"][1] - r["interval"][0])]
        total += len(finite)
        held_count += sum(r["interval_holds_truth"] for r in finite)
    goals = [r["within_goal"] for rows in params.values() for r in (rows if isinstance(rows, list) else [rows])
             if r["within_goal"] is not None]
    return {
        "reality": reality,
        "truth": truth,
        "params": params,
        "not_identified": {k: truth.get(k) for k in NOT_IDENTIFIED if k in truth},
        "replay_rmse_nominal": round(nominal_err["joint_pos_rmse_rad_all"], 6),
        "replay_rmse_calibrated": round(calibrated_err["joint_pos_rmse_rad_all"], 6),
        "replay_rmse_ratio": round(calibrated_err["joint_pos_rmse_rad_all"] / nominal_err["joint_pos_rmse_rad_all"], 4),
        "heldout_open_loop": {"nominal": nominal_err, "calibrated": calibrated_err},
        "fit_wall_s": result.fit_wall_s,
        "fit_log_s": round(fit_log.duration_s, 1),
        "fit_window_stride": window_stride,
        "coverage": round(held_count / max(total, 1), 3),
        "within_goal": f"{sum(goals)}/{len(goals)}",
        "interval_inflation_over_iid": result.interval_inflation,
        "collect_wall_s": round(collect_wall, 1),
        "collect": {"fit": collect_fit.get("ticks"), "heldout": collect_held.get("ticks"),
                    "attempts": {"fit": collect_fit.get("attempts", 1), "heldout": collect_held.get("attempts", 1)},
                    "stopped_attempts": collect_fit.get("earlier_attempts_stopped", [])
                    + collect_held.get("earlier_attempts_stopped", [])},
        "bridge": {k: bridge_stats.get(k) for k in ("real_time_factor", "lockstep_waits") if k in bridge_stats},
        "bridge_lockstep_wait_s": LOCKSTEP_WAIT_S,
        "cpu_count": os.cpu_count(),
        "work_dir": str(work),
    }
