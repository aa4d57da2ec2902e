"""``t2e validate``: compare a logged robot run with the simulator under a configuration."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import AgentOpt, ConfigOpt, DataOpt, SetOpt, build_config, print_json


def validate(
    run_dir: Optional[Path] = typer.Argument(None, help="A run folder: t2e deploy, t2e sysid collect or t2e run."),
    out: Path = typer.Option(..., "--out", help="Folder for validation.json and report.html."),
    episode: Optional[str] = typer.Option(None, "--episode", "-e", help="The episode a deployment drove (a t2e run "
                                          "folder names its own)."),
    closed_loop: bool = typer.Option(True, "--closed-loop/--open-loop-only", help="Also re-run the episode in "
                                     "simulation and compare the two runs."),
    campaign: bool = typer.Option(False, "--campaign", help="Instead of one run: deploy --episodes against a "
                                  "--reality bridge and re-simulate each with the nominal and the --calibrated robot."),
    reality: str = typer.Option("random:1", "--reality", help="With --campaign: the bridge's reality."),
    episodes: str = typer.Option("1,2", "--episodes", help="With --campaign: episode ids, comma-separated."),
    calibrated: Optional[Path] = typer.Option(None, "--calibrated", help="With --campaign: calibrated.yaml of "
                                              "t2e sysid fit (without it: deployed and measured only, a folder t2e "
                                              "report reads for its deploy-side table)."),
    agent: Optional[str] = AgentOpt,
    trigger: str = typer.Option("deviation", "--trigger", help="With --campaign: the deployment's trigger "
                                "(none: no dialogue)."),
    max_steps: int = typer.Option(12, "--max-steps", help="With --campaign: reasoning steps per episode."),
    domain_id: int = typer.Option(221, "--domain-id", help="With --campaign: DDS domain on lo."),
    resimulate: bool = typer.Option(False, "--resimulate", help="With --campaign: keep the episodes' deployments "
                                    "and re-run only their re-simulations (a new --calibrated robot, say)."),
    data: Optional[Path] = DataOpt,
    json_: bool = typer.Option(False, "--json", help="Print validation.json."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Open loop (the logged commands replayed in windows: joint, rate, attitude and contact errors) and closed loop
    (the episode re-run in simulation: APE/RPE, nDTW, drift, triggers, SR/NE/SPL/Count predicted vs measured).
    With --campaign: episodes deployed against a reality bridge, each re-simulated under the nominal and the
    calibrated robot; one table of predicted vs measured (a campaign started again keeps finished episodes, and an
    episode's finished deployment)."""
    from talk2escape.validation.validate import validate as run_validation

    def progress(msg: str) -> None:
        print(f"[t2e validate] {msg}", file=sys.stderr, flush=True)

    if campaign:
        from talk2escape.config import ConfigError
        from talk2escape.validation.campaign import run_campaign

        if calibrated is not None and not calibrated.exists():
            typer.echo(f"t2e validate --campaign: --calibrated {calibrated}: no such file (the calibrated.yaml of "
                       "t2e sysid fit)", err=True)
            raise typer.Exit(2)
        try:
            summary = run_campaign(reality, [e.strip() for e in episodes.split(",") if e.strip()], calibrated, out,
                                   domain_id, max_steps, data, progress, resimulate=resimulate, agent=agent,
                                   trigger=trigger)
        except (ConfigError, KeyError, RuntimeError) as exc:
            typer.echo(f"t2e validate --campaign: {exc}", err=True)
            raise typer.Exit(1) from None
        if json_:
            print_json(summary)
            return
        def f(v):
            return "-" if v is None else f"{v:.3g}"

        kind = "validation" if calibrated is not None else "deployment"
        typer.echo(f"{kind} campaign, reality {reality}, episodes {', '.join(summary['episodes'])}:")
        if calibrated is not None:
            typer.echo(f"  {'':20s} {'measured':>9s} {'nominal':>9s} {'|gap|':>7s} {'calibrated':>10s} {'|gap|':>7s}")
        for k, row in summary["table"].items():
            if calibrated is None:
                typer.echo(f"  {k:20s} {f(row['measured']):>9s}")
                continue
            typer.echo(f"  {k:20s} {f(row['measured']):>9s} {f(row['nominal']):>9s} {f(row['nominal_abs_gap']):>7s} "
                       f"{f(row['calibrated']):>10s} {f(row['calibrated_abs_gap']):>7s}")
        typer.echo(f"  outputs  {out}/campaign.json, {out}/ep*/")
        return
    if run_dir is None or not run_dir.is_dir():
        typer.echo(f"t2e validate: {run_dir}: not a run folder", err=True)
        raise typer.Exit(2)
    cfg = build_config(config, set_)
    if config is None and (run_dir / "config.yaml").exists() and not set_:
        # the run's own configuration, robot section nominal unless -c says otherwise
        from talk2escape.config import RunConfig

        run_cfg = RunConfig.load(run_dir / "config.yaml")
        cfg = run_cfg.model_copy(update={"robot": cfg.robot})

    result = run_validation(run_dir, cfg, out, closed=closed_loop, episode_id=episode, data=data, progress=progress)
    if json_:
        print_json(result)
        return
    ol, cl = result.get("open_loop", {}), result.get("closed_loop", {})
    typer.echo(f"validate {run_dir}:")
    if "skipped" in ol:
        typer.echo(f"  open loop   skipped: {ol['skipped']}")
    else:
        typer.echo(f"  open loop   {ol['seconds']:.0f} s in {ol['windows']} windows: joint position RMSE "
                   f"{ol['joint_pos_rmse_rad_all'] * 1e3:.2f} mrad, velocity {ol['joint_vel_rmse_rad_s_all']:.3f} "
                   f"rad/s, attitude {ol['attitude_rmse_rad'] * 1e3:.2f} mrad, contact agreement "
                   f"{ol['contact_agreement']:.3f}")
    if "skipped" in cl:
        typer.echo(f"  closed loop skipped: {cl['skipped']}")
    elif cl:
        m = cl["metrics"]
        typer.echo(f"  closed loop APE {cl['trajectory']['ape_m']['rmse']:.2f} m, nDTW between paths "
                   f"{cl['ndtw_between_paths']:.2f}; SR {m['sr']['measured']} vs {m['sr']['predicted']}, NE "
                   f"{m['ne']['measured']} vs {m['ne']['predicted']} m (measured vs simulated)")
    typer.echo(f"  outputs     {out}/validation.json, {out}/report.html")
