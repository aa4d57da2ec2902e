"""``t2e sysid``: identify the robot from its own logs (collect an excitation run, fit the model to it)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import ConfigOpt, SetOpt, build_config, print_json

app = typer.Typer(no_args_is_help=True)


@app.command("collect")
def collect(
    network: str = typer.Option(..., "--network", help="Network interface to the robot (lo for t2e sim serve here)."),
    domain_id: int = typer.Option(0, "--domain-id", help="DDS domain id (the Go2 uses 0)."),
    out: Path = typer.Option(..., "--out", help="Run folder for log.mcap and the plan."),
    plan: str = typer.Option("floor", "--plan", help="floor (standing on the floor; the default) | hanging (on a "
                             "test stand, feet free) | walk (a velocity staircase under the MPC locomotion; "
                             "3 x 2 m of free floor)."),
    seconds: float = typer.Option(60.0, "--seconds", help="Length of the excitation plan."),
    servo: bool = typer.Option(True, "--servo/--no-servo", help="With --plan floor: sweep the payload's servo "
                               "during the sway (--no-servo: a robot without the servo payload)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Drive a documented excitation plan on the robot over DDS and log it (pre-flight, watchdog and e-stop as
    in t2e deploy). Exit status: 0 done; 1 stopped by the watchdog or Ctrl-C (motors damped); 2 refused."""
    from talk2escape.mission.deploy import PreflightError
    from talk2escape.robot.unitree import RobotConnectionError
    from talk2escape.robot.unitree_dds import DdsError
    from talk2escape.validation.collect import collect_over_dds
    from talk2escape.validation.excitation import PLANS, check_plan

    cfg = build_config(config, set_)
    makers = PLANS
    if plan not in makers:
        typer.echo(f"--plan {plan!r}: expected one of {', '.join(PLANS)}", err=True)
        raise typer.Exit(2)
    try:
        excitation = makers[plan](seconds, servo_sweep=servo) if plan == "floor" else makers[plan](seconds)
        check_plan(excitation)
    except ValueError as exc:
        typer.echo(f"--seconds/--plan: {exc}", err=True)
        raise typer.Exit(2) from None
    from tqdm import tqdm

    bar = tqdm(total=int(excitation.duration_s / 0.002), unit="tick", desc=f"sysid collect {plan}", file=sys.stderr, disable=None,
               mininterval=0.5)

    def tick(k: int) -> None:
        if k % 100 == 0:
            bar.n = k
            bar.refresh()

    try:
        outcome = collect_over_dds(cfg, network, domain_id, excitation, out, on_tick=tick,
                                   progress=lambda msg: tqdm.write(f"[t2e sysid collect] {msg}", file=sys.stderr))
    except (PreflightError, RobotConnectionError, DdsError) as exc:
        bar.close()
        typer.echo(f"t2e sysid collect: {exc}", err=True)
        typer.echo("t2e sysid collect: nothing moved" if isinstance(exc, PreflightError) else
                   "t2e sysid collect: stopped (motors damped)", err=True)
        _exit(2)
    bar.close()
    ran = outcome["ticks"] * 0.002
    typer.echo(f"sysid collect: plan {plan}, {ran:.1f} of {excitation.duration_s:.1f} s"
               + (f", stopped: {outcome['stopped']}" if outcome["stopped"] else "") + f"\n  log   {out}/log.mcap"
               f"\n  next  t2e sysid fit {out} --out {out}_fit")
    _exit(1 if outcome["stopped"] else 0)


@app.command("fit")
def fit(
    runs: list[Path] = typer.Argument(..., help="Run folders of t2e sysid collect or t2e deploy (their log.mcap)."),
    out: Path = typer.Option(..., "--out", help="Folder for estimates.json, calibrated.yaml, report.html."),
    params: Optional[Path] = typer.Option(None, "--params", help="YAML search space: a subset of motor_strength, "
                                          "joint_damping, joint_armature, joint_frictionloss, payload_mass_kg, "
                                          "payload_com_offset_m, foot_friction, each with min/max (default: all); "
                                          "command_latency_s is measured from the log."),
    workers: int = typer.Option(2, "--workers", help="Threads replaying the logs."),
    max_iters: int = typer.Option(30, "--max-iters", help="Optimiser iterations at most."),
    window_stride: int = typer.Option(1, "--window-stride", min=1, help="The last pass replays every n-th window "
                                      "(2: about half the time; the intervals then rest on half the windows)."),
    json_: bool = typer.Option(False, "--json", help="Print estimates.json."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Identify the robot's parameters from its logs with mujoco.sysid; write the calibrated configuration."""
    import json

    from tqdm import tqdm

    from talk2escape.validation.identify import SpaceError, fit as fit_logs, load_space, write_fit_outputs
    from talk2escape.validation.log import LogError, read_robot_log
    from talk2escape.validation.replay import ReplayConfig

    cfg = build_config(config, set_)
    try:
        space = load_space(params)
        logs = [read_robot_log(r) for r in runs]
    except (SpaceError, LogError) as exc:
        typer.echo(f"t2e sysid fit: {exc}", err=True)
        raise typer.Exit(2) from None
    bar = tqdm(total=max_iters, unit="iter", desc="sysid fit", file=sys.stderr, disable=None)

    def progress(i: int, cost: float) -> None:
        bar.n = min(i, max_iters)
        bar.set_postfix(cost=f"{cost:.4g}")
        bar.refresh()

    try:
        replay_config = ReplayConfig(align_commands=True, window_stride=window_stride)
        result = fit_logs(logs, cfg, space, replay_config, workers=workers, max_iters=max_iters, progress=progress)
    except LogError as exc:
        bar.close()
        typer.echo(f"t2e sysid fit: {exc}", err=True)
        raise typer.Exit(2) from None
    bar.close()
    paths = write_fit_outputs(result, logs, cfg, out, [str(r) for r in runs])
    if json_:
        print_json(json.loads(paths["estimates"].read_text()))
        return
    typer.echo(f"sysid fit: {sum(l.duration_s for l in logs):.0f} s of logs in {result.fit_wall_s:.0f} s "
               f"({result.iterations} iterations); scaled residual {result.residual_before:.3g} -> "
               f"{result.residual_after:.3g}")
    for name, p in result.params.items():
        v, lo, hi = p["value"], p["ci_low"], p["ci_high"]
        if isinstance(v, list):
            typer.echo(f"  {name:22s} mean {sum(v) / len(v):.4g}  (per element in estimates.json)")
        else:
            typer.echo(f"  {name:22s} {v:.4g}  [{lo:.4g}, {hi:.4g}]  nominal {p['nominal']:.4g}")
    typer.echo(f"  outputs   {out}/estimates.json, {out}/calibrated.yaml (use with -c), {out}/report.html")


def _exit(code: int) -> None:
    """Leave without the interpreter's teardown (CycloneDDS' threads can hang it; everything is written)."""
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
