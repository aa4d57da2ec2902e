"""Identify a Go2's physical parameters from its own logs, on ``mujoco.sysid``.

The parts, as in ``mujoco.sysid``: a :class:`mujoco.sysid.ParameterDict` (the search space, from
:func:`parameter_space`), a residual builder (:func:`build_residual`: the logged commands replayed in
windows by :class:`~talk2escape.validation.replay.Replay`, scaled errors of joint positions, velocities and
foot forces, less what an error of a window's inferred start state would explain), one optimiser (``mujoco.sysid.optimize`` with MuJoCo's Levenberg-Marquardt least squares and
its finite-difference Jacobian), and the 95 % intervals of ``mujoco.sysid.calculate_intervals``.

Why not ``mujoco.sysid``'s own rollout (``ModelSequences`` + ``sysid_rollout``): it drives a model's actuators
with logged controls, while a Unitree motor board closes its PD loop on the measured joint state every tick
(``tau = tau_ff + kp (q* - q) + kd (dq* - dq)``, clipped) with gains that change from stance to swing. That law
is the simulated Go2's (``sim/robot.py``), so the replay steps it the same way; ``optimize`` and
``calculate_intervals`` take any residual function, and this one evaluates a batch of parameter points
(the Jacobian's columns) at once, every point's windows simulations of one ``mujoco.batch`` on worker threads.

What the data makes observable (the excitation plan's docstring says which part excites what):
``motor_strength`` (12), ``joint_damping``, ``joint_armature``, ``joint_frictionloss``, ``payload_mass_kg`` and
``foot_friction`` by the fit (no foot slips, but the coefficient sets how stiffly a stance foot holds sideways:
MuJoCo's elliptic friction cone is regularised in proportion to it, and the feet outrank the floor, so theirs is the
contact's), and ``payload_com_offset_m`` with them (weakly: it shifts a few newtons between the stance feet, and it
means nothing without a payload, where its interval spans its whole range). Measured, not fitted:
``command_latency_s`` from which logged command each tick applied
(:func:`~talk2escape.validation.replay.align_commands`), ``imu_gyro_bias_rad_s`` in closed form from the still
stand. ``actuator_lag_s`` (a first-order lag of the torque, a fraction of a tick) is fitted as the share of the
previous tick's torque that a tick still applies, ``exp(-dt / lag)``: that share moves the replay linearly from zero
lag, where the lag itself has no slope at all, and it is reported back in seconds. Left unmodelled, a 1 ms lag read
as 1.5 % less joint damping.

Intervals: ``calculate_intervals`` assumes independent, equal-variance residuals, but a replay's errors are
smooth in time and shared within a window (each window's start state is inferred, not measured exactly), so
its intervals come out far too narrow (``interval_inflation`` in ``estimates.json`` says by how much). The
intervals reported are cluster-robust, with the windows as the independent samples (:func:`cluster_intervals`), on
a Jacobian taken afresh at the estimate with steps that span contact events (:func:`jacobian_at`).
"""

from __future__ import annotations

import dataclasses
import io
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from talk2escape.config import RunConfig, per_motor
from talk2escape.validation.log import RobotLog
from talk2escape.sim.robot import CONTROL_PERIOD
from talk2escape.validation.replay import (CommandAlignment, Replay, ReplayConfig, gyro_bias_from_still,
                                           open_loop_errors)

# name: (lower, upper, per motor) of the default search space (wider than the reality stand-in's ranges)
DEFAULT_SPACE: dict[str, dict] = {
    "motor_strength": dict(min=0.5, max=1.5, per_motor=True),
    "joint_damping": dict(min=0.0, max=2.0),
    "joint_armature": dict(min=0.002, max=0.1),
    "joint_frictionloss": dict(min=0.0, max=1.5),
    "payload_mass_kg": dict(min=0.0, max=5.0),
    "command_latency_s": dict(min=0.0, max=0.04),
    "payload_com_offset_m": dict(min=-0.1, max=0.1),
    "foot_friction": dict(min=0.3, max=1.5),
    "actuator_lag_s": dict(min=0.0, max=0.002),
}
VECTOR_SIZE = {"payload_com_offset_m": 3}  # parameters that are vectors whatever per_motor says
NOT_IDENTIFIED: dict[str, str] = {}
XTOL = 1e-6  # the optimiser's relative step below which a pass ends
PASS_START_NUDGE = 0.002  # share of a parameter's box a later pass starts off a bound the last pass ended on
# the factor the optimiser's regulariser grows by per rejected trial step: MuJoCo's default (10^0.1) climbs from
# its floor to this problem's scale in some forty trials, each a full replay (half of a fit's time was those)
MU_FACTOR = 10 ** 0.5
# the lag is fitted as the share of the previous tick's torque a tick still applies (lag_weight), reported in seconds
LAG_WEIGHT = "actuator_lag_weight"


def lag_weight(lag_s):
    """``exp(-dt / lag)``: the share of the previous tick's applied torque that is left after one tick."""
    lag = np.asarray(lag_s, float)
    return np.where(lag > 0, np.exp(-CONTROL_PERIOD / np.maximum(lag, 1e-300)), 0.0)


def lag_of_weight(weight):
    """The lag time constant (s) of a lag weight (inverse of :func:`lag_weight`)."""
    w = np.clip(np.asarray(weight, float), 0.0, 1.0 - 1e-12)
    return np.where(w > 0, -CONTROL_PERIOD / np.log(np.maximum(w, 1e-300)), 0.0)


class SpaceError(ValueError):
    """A parameter space file that names an unknown parameter or gives bad bounds (the message names it)."""


def load_space(path: str | Path | None) -> dict[str, dict]:
    """The search space: ``DEFAULT_SPACE``, or a YAML of a subset of its names, each with ``min``/``max``
    (and ``per_motor: true|false`` for motor strength and damping)."""
    if path is None:
        return {k: dict(v) for k, v in DEFAULT_SPACE.items()}
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise SpaceError(f"{path}: cannot read the parameter space ({exc})") from None
    if not isinstance(raw, dict):
        raise SpaceError(f"{path}: expected a mapping of parameter names")
    space = {}
    for name, spec in raw.items():
        if name not in DEFAULT_SPACE:
            raise SpaceError(f"{path}: {name}: not an identifiable parameter (one of {', '.join(DEFAULT_SPACE)})")
        spec = dict(DEFAULT_SPACE[name], **(spec or {}))
        unknown = set(spec) - {"min", "max", "per_motor"}
        if unknown:
            raise SpaceError(f"{path}: {name}: unknown keys {sorted(unknown)} (min, max, per_motor)")
        try:
            lo, hi = float(spec["min"]), float(spec["max"])
        except (TypeError, ValueError):
            raise SpaceError(f"{path}: {name}: min and max must be numbers") from None
        if not lo < hi:
            raise SpaceError(f"{path}: {name}: min {lo} must be below max {hi}")
        space[name] = dict(min=lo, max=hi, per_motor=bool(spec.get("per_motor", False)))
    return space


def parameter_space(cfg: RunConfig, space: dict[str, dict]):
    """The :class:`mujoco.sysid.ParameterDict` to fit, its nominal values from ``cfg.robot``."""
    from mujoco import sysid

    pd = sysid.ParameterDict()
    for name, spec in space.items():
        nominal = getattr(cfg.robot, name)
        if name == "actuator_lag_s":
            lo, hi = lag_weight([spec["min"], spec["max"]])
            pd.add(sysid.Parameter(LAG_WEIGHT, float(np.clip(lag_weight(nominal), lo, hi)), float(lo), float(hi)))
            continue
        if name in VECTOR_SIZE:
            nominal = np.asarray(nominal, float)
        elif spec.get("per_motor"):
            nominal = np.asarray(per_motor(nominal), float)
        else:
            nominal = float(np.mean(nominal))
        n = np.size(nominal)
        lo, hi = np.full(n, spec["min"]), np.full(n, spec["max"])
        pd.add(sysid.Parameter(name, np.clip(nominal, lo, hi), lo, hi))
    return pd


def overrides_of(pd, x: np.ndarray | None = None) -> dict:
    """A Replay parameter dict from the ParameterDict (at ``x``, its vector, when given)."""
    if x is not None:
        pd = pd.copy()
        pd.update_from_vector(np.asarray(x, float))
    out = {}
    for name, p in pd.parameters.items():
        v = np.asarray(p.value, float)
        if name == LAG_WEIGHT:
            out["actuator_lag_s"] = float(lag_of_weight(v[0]))
            continue
        out[name] = v.tolist() if v.size > 1 else float(v[0])
    return out


# ---- the residual ------------------------------------------------------------------------------------------
def stacked_residual(replays: list[Replay], params: dict) -> np.ndarray:
    """Every log's scaled residual under ``params``, one after the other."""
    return np.concatenate([r.residual(r.run(params)) for r in replays])


class ResidualFn:
    """``(x, params) -> ([r], None, None)`` for ``mujoco.sysid.optimize``; ``x`` one point (n,) or a batch
    (n, k), whose columns run together: every point's windows are simulations of one ``mujoco.batch`` on
    ``workers`` threads."""

    def __init__(self, logs: list[RobotLog], cfg: RunConfig, replay_config: ReplayConfig, biases, workers: int = 2,
                 start_params: dict | None = None):
        self.replays = [Replay(log, cfg, config=replay_config, gyro_bias=b, start_params=start_params, threads=workers)
                        for log, b in zip(logs, biases)]
        self.evaluations = 0

    def evaluate(self, params: dict) -> np.ndarray:
        """The stacked residual at one point."""
        self.evaluations += 1
        return stacked_residual(self.replays, params)

    def __call__(self, x, params):
        x = np.asarray(x, float)
        if x.ndim == 1:
            return [self.evaluate(overrides_of(params, x))], None, None
        points = [overrides_of(params, x[:, i]) for i in range(x.shape[1])]
        self.evaluations += len(points)
        per_log = [[rep.residual(run) for run in rep.run_many(points)] for rep in self.replays]
        cols = [np.concatenate([runs[i] for runs in per_log]) for i in range(len(points))]
        return [np.stack(cols, axis=1)], None, None


def window_clusters(replays: list[Replay]) -> np.ndarray:
    """For each element of the stacked residual, the window it belongs to (numbered over all logs)."""
    labels, first = [], 0
    for rep in replays:
        n_cov = len(rep.windows.covered)
        win = np.repeat(np.arange(len(rep.windows.n)), rep.windows.n) + first
        for width in _residual_widths(rep):
            labels.append(np.repeat(win, width))
        first += len(rep.windows.n)
        assert len(win) == n_cov
    return np.concatenate(labels)


def cluster_intervals(r: np.ndarray, J: np.ndarray, clusters: np.ndarray, alpha: float = 0.05) -> np.ndarray:
    """95 % half-widths from the cluster-robust ("sandwich") covariance with windows as clusters:
    ``H^-1 (sum_w J_w' r_w r_w' J_w) H^-1``, ``H = J'J``, Student's t with (windows - 1) degrees of freedom.

    Each window restarts from a logged state that is not exact (the base's height and velocity are inferred
    from the stance feet), so a window's errors are correlated with each other and independent of the other
    windows': the window, not the tick, is the independent sample."""
    import scipy.special

    # a parameter the residual does not depend on (a payload's offset without a payload) is not identified:
    # its interval is unbounded
    col = np.linalg.norm(J, axis=0)
    seen = col > 1e-9 * max(float(col.max()), 1e-300)
    half = np.full(J.shape[1], np.inf)
    # columns scaled to unit norm first: the parameters' units differ by orders of magnitude (an armature in kg m^2
    # beside a mass in kg), and pinv's cut-off on the unscaled J'J would drop a well-measured direction, giving it a
    # zero-width interval
    scale = col[seen]
    Js = J[:, seen] / scale
    H_inv = np.linalg.pinv(Js.T @ Js)
    n_w = int(clusters.max()) + 1
    G = np.zeros((n_w, Js.shape[1]))
    np.add.at(G, clusters, Js * r[:, None])
    meat = G.T @ G * n_w / max(n_w - 1, 1)
    cov = H_inv @ meat @ H_inv
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None)) / scale
    half[seen] = sd * scipy.special.stdtrit(max(n_w - 1, 1), 1 - alpha / 2)
    return half


@dataclass
class FitResult:
    params: dict  # name -> {value, ci_low, ci_high, nominal}
    residual_before: float  # mean squared scaled residual at the nominal point
    residual_after: float
    fit_wall_s: float
    iterations: int
    evaluations: int
    open_loop_before: dict
    open_loop_after: dict
    interval_inflation: float  # cluster-robust half-width over calculate_intervals' (median over parameters)
    window_stride: int = 1  # the last pass replayed every n-th window

    def as_json(self) -> dict:
        return {"params": self.params, "residual_before": self.residual_before, "residual_after": self.residual_after,
                "fit_wall_s": self.fit_wall_s, "iterations": self.iterations, "evaluations": self.evaluations,
                "interval_inflation": self.interval_inflation, "window_stride": self.window_stride,
                "open_loop_before": self.open_loop_before, "open_loop_after": self.open_loop_after,
                "not_identified": NOT_IDENTIFIED}

    def overlay(self) -> dict:
        """The calibrated configuration: ``robot.*`` values every command takes with ``-c``."""
        robot = {}
        for name, p in self.params.items():
            v = p["value"]
            robot[name] = [round(float(x), 6) for x in v] if isinstance(v, list) else round(float(v), 6)
        return {"robot": robot}


def fit(logs: list[RobotLog], cfg: RunConfig | None = None, space: dict[str, dict] | None = None,
        replay_config: ReplayConfig = ReplayConfig(align_commands=True), workers: int = 2, max_iters: int = 30,
        progress: Callable[[int, float], None] | None = None) -> FitResult:
    """Identify the parameters of ``space`` (default: :data:`DEFAULT_SPACE`) from ``logs`` on the model of
    ``cfg`` (default: the nominal robot). ``progress(iteration, cost)`` after each optimiser iteration."""
    from mujoco import sysid

    cfg = cfg or RunConfig()
    space = space if space is not None else load_space(None)
    t0 = time.monotonic()
    # the gyro bias first, in closed form (the replays start their windows from bias-corrected rates)
    stills = [gyro_bias_from_still(log) for log in logs]
    w = np.array([1.0 / np.maximum(se, 1e-9) ** 2 for _, se in stills])
    bias = (w * np.array([b for b, _ in stills])).sum(axis=0) / w.sum(axis=0)
    bias_se = 1.0 / np.sqrt(w.sum(axis=0))
    # with aligned commands the latency is measured from the motor boards' torque reports, not fitted
    if replay_config.align_commands:
        space = {k: v for k, v in space.items() if k != "command_latency_s"}
    pd0 = parameter_space(cfg, space)
    start = pd0.copy().move_off_bounds()
    # what the space leaves out stays the configuration's (the replays' defaults)
    # Three passes when the windows' start states are refined (ReplayConfig.refine_start_s): a start refined under
    # the wrong robot absorbs part of the difference (a payload's weight read as a lower trunk), so a coarse first
    # pass (every third window) fits from the stance-foot inference, a second refines those windows' starts under
    # the first pass's robot and fits again, and the last refines every start under the second's and fits all
    # windows. Two passes left a motor strength 0.16 % and the payload 6 % off on a DDS log where starts refined
    # under the truth give 0.05 % and 1 %: the first pass's robot is too far off to refine under.
    refine = replay_config.refine_start_s > 0
    coarse = dataclasses.replace(replay_config, window_stride=3)
    passes = [dataclasses.replace(coarse, refine_start_s=0.0), coarse, replay_config] if refine else [replay_config]
    biases = [bias] * len(logs)
    fn = ResidualFn(logs, cfg, passes[0], biases, workers)
    alignments = [rep.alignment for rep in fn.replays if rep.alignment is not None]  # each replay aligned its log
    iterations = 0
    evaluations = 0
    opt = start
    for i, pass_config in enumerate(passes):
        if i > 0:
            evaluations += fn.evaluations
            fn = ResidualFn(logs, cfg, pass_config, biases, workers, start_params=overrides_of(opt))

        def on_iter(trace, done=iterations, size=_residual_size(fn.replays)):
            if progress is not None:
                progress(done + len(trace), float(trace[-1].objective) / max(1, size))

        # the optimiser's own per-iteration lines go to a buffer (stdout may carry --json); progress() reports
        # a later pass starts where the last ended, just off any bound it reached (MuJoCo's default nudge, 5 %
        # of the box, put 0.25 kg on a payload fitted as none and cost each pass three iterations to undo)
        x0 = opt.copy().move_off_bounds(fraction=PASS_START_NUDGE) if i else opt
        # xtol: a step under 1e-6 of the parameters ends a pass (the intervals are a few 1e-4 wide; the default
        # 1e-8 spent iterations on digits no interval resolves)
        opt, result = sysid.optimize(x0, fn, optimizer="mujoco", verbose=False, max_iters=max_iters,
                                     x_scale=np.array(_scales(start)), iter_callback=on_iter, eps=1e-6,
                                     xtol=XTOL, mu_factor=MU_FACTOR, output=io.StringIO())
        iterations += len(result.extras.get("objective", []))
    # before and after on the last pass's replays (all windows, refined starts)
    r0 = fn(pd0.as_vector(), pd0)[0][0]
    ol_before = _open_loop(fn, overrides_of(pd0))
    r1 = fn(opt.as_vector(), opt)[0][0]
    ol_after = _open_loop(fn, overrides_of(opt))
    J = jacobian_at(fn, opt)
    evaluations += fn.evaluations
    _, half_iid = sysid.calculate_intervals([r1], J)
    half = cluster_intervals(r1, J, window_clusters(fn.replays))
    finite = np.isfinite(half) & np.isfinite(half_iid)
    inflation = float(np.median(half[finite] / np.maximum(np.asarray(half_iid)[finite], 1e-12)))
    params = {}
    off = 0
    for name, p in opt.parameters.items():
        n = p.size
        v, h = np.asarray(p.value, float).ravel(), half[off:off + n]
        lo_b, hi_b = p.min_value.ravel(), p.max_value.ravel()
        nominal = np.asarray(pd0.parameters[name].nominal, float).ravel()
        entry = dict(value=v, ci_low=np.maximum(v - h, lo_b), ci_high=np.minimum(v + h, hi_b), nominal=nominal)
        if name == LAG_WEIGHT:  # reported in seconds (the map is monotonic, so the interval maps end to end)
            name, entry = "actuator_lag_s", {k: lag_of_weight(a) for k, a in entry.items()}
        digits = 7 if name == "actuator_lag_s" else 6
        params[name] = {k: (a.round(digits).tolist() if n > 1 else round(float(a[0]), digits)) for k, a in entry.items()}
        off += n
    nominal_bias = np.asarray(cfg.robot.imu_gyro_bias_rad_s, float)
    params["imu_gyro_bias_rad_s"] = dict(value=bias.round(6).tolist(), ci_low=(bias - 1.96 * bias_se).round(6).tolist(),
                                         ci_high=(bias + 1.96 * bias_se).round(6).tolist(),
                                         nominal=nominal_bias.tolist())
    if alignments:
        params["command_latency_s"] = measured_latency(alignments, float(cfg.robot.command_latency_s))
    return FitResult(params=params, residual_before=float(r0 @ r0 / r0.size), residual_after=float(r1 @ r1 / r1.size),
                     fit_wall_s=round(time.monotonic() - t0, 2), iterations=iterations,
                     evaluations=evaluations, open_loop_before=ol_before, open_loop_after=ol_after,
                     interval_inflation=round(inflation, 3), window_stride=replay_config.window_stride)


def jacobian_at(fn: ResidualFn, pd, step: float = 1e-3) -> np.ndarray:
    """The residual's Jacobian at ``pd`` by central differences, each parameter stepped by ``step`` of its box
    (one-sided at a bound), for the intervals.

    Not the optimiser's last Jacobian: that one is taken with steps of 1e-6 of a parameter's scale, and at that
    scale a foot contact that opens or closes one tick earlier makes a foot force jump by newtons, so some columns
    come out hundreds of times too large and their intervals collapse (measured on a 60 s DDS log: coverage 0.29
    with it, 0.55 at 1e-3 of each box and 0.30 at 1e-4). A thousandth of the box spans many such events and
    averages them out."""
    x = pd.as_vector()
    lo, hi = pd.get_bounds()
    h = step * (hi - lo)
    up, down = np.minimum(x + h, hi), np.maximum(x - h, lo)
    n = len(x)
    X = np.concatenate([np.where(np.eye(n, dtype=bool), up[:, None], x[:, None]),
                        np.where(np.eye(n, dtype=bool), down[:, None], x[:, None])], axis=1)
    R = fn(X, pd)[0][0]
    return (R[:, :n] - R[:, n:]) / (up - down)[None, :]


def measured_latency(alignments: list[CommandAlignment], nominal: float) -> dict:
    """The command latency from the command alignments: the most common delay (ticks weighted by how many tell),
    with the interval of one tick's resolution (the robot applies commands at its 500 Hz ticks, so a latency
    anywhere within half a tick of the delay looks the same)."""
    votes: dict[int, int] = {}
    for a in alignments:
        votes[a.delay_ticks] = votes.get(a.delay_ticks, 0) + a.telling_ticks
    ticks = max(votes, key=votes.get)
    value = max(0, ticks) * CONTROL_PERIOD  # stamps that run ahead of the robot's ticks are no negative latency
    return dict(value=round(value, 6), ci_low=round(max(0.0, value - 0.5 * CONTROL_PERIOD), 6),
                ci_high=round(value + 0.5 * CONTROL_PERIOD, 6), nominal=nominal,
                delay_share=round(float(np.mean([a.delay_share for a in alignments])), 4))


def _scales(pd) -> list[float]:
    """Per-parameter scale for the optimiser: a tenth of each box."""
    lo, hi = pd.get_bounds()
    return list(0.1 * (hi - lo))


def _residual_widths(rep: Replay) -> tuple[int, ...]:
    """Channels per tick of each part of a replay's residual (joint positions, velocities, foot forces)."""
    return (12, 12, 4) if rep.config.use_force and not rep.hanging else (12, 12)


def _residual_size(replays: list[Replay]) -> int:
    return sum(int(rep.windows.n.sum()) * sum(_residual_widths(rep)) for rep in replays)


def _open_loop(fn: ResidualFn, params: dict) -> dict:
    """The open-loop errors of the first log under ``params`` (joint RMSE etc.; see replay.open_loop_errors)."""
    rep = fn.replays[0]
    return open_loop_errors(rep, rep.run(params))


def calibrated_config(cfg: RunConfig, result: FitResult) -> RunConfig:
    """``cfg`` with the identified robot."""
    return cfg.model_copy(update={"robot": cfg.robot.model_copy(update=result.overlay()["robot"])})


def write_fit_outputs(result: FitResult, logs: list[RobotLog], cfg: RunConfig, out: Path,
                      sources: list[str] | None = None) -> dict[str, Path]:
    """``estimates.json``, ``calibrated.yaml`` (a ``-c`` overlay) and ``report.html`` into ``out``."""
    import json

    from talk2escape.validation import report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    est = result.as_json() | {"logs": sources or []}
    (out / "estimates.json").write_text(json.dumps(est, indent=1))
    (out / "calibrated.yaml").write_text(
        "# the robot identified by t2e sysid fit: pass with -c to any command (t2e run, tune, deploy, sim serve)\n"
        + yaml.safe_dump(result.overlay(), sort_keys=False))
    bias = np.asarray(result.params["imu_gyro_bias_rad_s"]["value"], float)
    rep = Replay(logs[0], cfg, gyro_bias=bias)
    nominal = {k: p["nominal"] for k, p in result.params.items() if k != "imu_gyro_bias_rad_s"}
    fitted = {k: p["value"] for k, p in result.params.items() if k != "imu_gyro_bias_rad_s"}
    sims = {"nominal model": rep.run(nominal), "calibrated model": rep.run(fitted)}
    errors = {k: open_loop_errors(rep, v) for k, v in sims.items()}
    summary = (f"<p>{len(logs)} log(s), {sum(l.duration_s for l in logs):.0f} s; fit {result.fit_wall_s:.0f} s, "
               f"{result.iterations} iterations, {result.evaluations} replays. Scaled residual (mean square) "
               f"{result.residual_before:.4g} before, {result.residual_after:.4g} after. Joint position RMSE "
               f"{errors['nominal model']['joint_pos_rmse_rad_all'] * 1e3:.2f} mrad nominal, "
               f"{errors['calibrated model']['joint_pos_rmse_rad_all'] * 1e3:.2f} mrad calibrated.</p>"
               + ("<p>Not identified: " + "; ".join(f"<b>{k}</b>: {v}" for k, v in NOT_IDENTIFIED.items()) + "</p>"
                  if NOT_IDENTIFIED else ""))
    report.write_page(out / "report.html", "System identification", [
        ("Summary", summary),
        ("Parameters", report.parameter_table(result.params)),
        ("Measured and simulated joints, before and after", report.trace_figure(rep, sims)),
        ("Open-loop joint error per joint", report.joint_error_figure(errors)),
    ])
    return {"estimates": out / "estimates.json", "calibrated": out / "calibrated.yaml", "report": out / "report.html"}
