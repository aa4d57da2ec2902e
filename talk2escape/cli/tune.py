"""``t2e tune``: controller tuning against scored scenarios (tuning/study.py), its scenarios and example space."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer
import yaml

from talk2escape.cli.common import ConfigOpt, SetOpt, build_config, print_json
from talk2escape.tuning.search import GUARD_PENALTY

app = typer.Typer(invoke_without_command=True, no_args_is_help=False,
                  help="Tune locomotion.* / tracker.* fields with Optuna against scored scenarios.")


def _fail(exc: Exception) -> None:
    typer.echo(str(exc), err=True)
    raise typer.Exit(2) from None


@app.callback()
def tune(
    ctx: typer.Context,
    space: Optional[Path] = typer.Option(None, "--space", help="Search space YAML (start from `t2e tune example-space`)."),
    scenarios: Optional[str] = typer.Option(None, "--scenarios", help="Comma-separated training scenarios (`t2e tune scenarios`)."),
    trials: int = typer.Option(30, "--trials", min=1, help="Finished trials (complete or pruned) the study should have."),
    workers: int = typer.Option(1, "--workers", "-w", min=1, max=16, help="Processes sharing the study (--backend "
                                "mjx: processes of the report's CPU re-scores)."),
    study: Optional[Path] = typer.Option(None, "--study", help="Study folder (re-run the same command to resume)."),
    storage_url: Optional[str] = typer.Option(None, "--storage", help="Keep the trials in a PostgreSQL database "
                                              "instead of DIR/study.db, shared by `t2e tune` on many machines "
                                              "(each with its own --study folder): "
                                              "postgresql+psycopg2://USER@HOST:PORT/DB. The folder remembers it."),
    sampler: str = typer.Option("tpe", "--sampler", help="tpe | cmaes | random"),
    multi_objective: bool = typer.Option(False, "--multi-objective", help="Two objectives: tracking score and energy "
                                         "per metre; reports the Pareto front."),
    train_seeds: str = typer.Option("0,1", "--train-seeds", help="Seeds of the search, e.g. 0,1 or 0-3."),
    heldout_seeds: str = typer.Option("100,101,102", "--heldout-seeds", help="Seeds of the report (disjoint from training)."),
    report_scenarios: Optional[str] = typer.Option(None, "--report-scenarios",
                                                   help="Scenarios of the before/after table: comma-separated, or 'all' "
                                                        "(default: the training scenarios)."),
    report: bool = typer.Option(True, "--report/--no-report", help="Write DIR/report after the search."),
    scenarios_file: Optional[Path] = typer.Option(None, "--scenarios-file", help="Another scenarios YAML."),
    seed: int = typer.Option(0, "--seed", help="Sampler seed."),
    backend: str = typer.Option("cpu", "--backend", help="cpu: each trial runs the scenarios on the CPU controller | "
                                "mjx: each generation of --population trials is one batched MJX rollout (GPU; the "
                                "--train-seeds are its disturbance seeds, --scenarios the CPU re-score of the report)."),
    population: int = typer.Option(16, "--population", min=1, help="--backend mjx: trials per rollout."),
    objective: str = typer.Option("mean", "--objective", help="mean: mean score over scenarios and seeds | "
                                  "worst-relative: the worst training scenario's score relative to the base "
                                  "configuration's (better everywhere, not on average) | target-guarded: the first "
                                  f"scenario's score relative to the base, plus {GUARD_PENALTY:g}x every other scenario's "
                                  "excess over the base (gain on the target, nothing else worse)."),
    guard_slack: float = typer.Option(0.0, "--guard-slack", min=0.0, max=0.5, help="--objective target-guarded: "
                                      "a guarded scenario is charged only beyond this share worse than the base "
                                      "(0.02: up to 2 % worse is free)."),
    start_from: Optional[list[Path]] = typer.Option(None, "--start-from", help="A run configuration (e.g. an earlier "
                                                    "study's best.yaml) whose values of the space's parameters are "
                                                    "tried right after the baseline; repeatable."),
    progress_bar: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar on stderr."),
    json_: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """t2e tune --space SPACE.yaml --scenarios NAMES --trials N --workers K --study DIR: a resumable Optuna study;
    writes DIR/best.yaml (use it as --config) and DIR/report/."""
    if ctx.invoked_subcommand is not None:
        return
    if space is None or scenarios is None or study is None:
        typer.echo(ctx.get_help())
        typer.echo("\nt2e tune: --space, --scenarios and --study are needed (see `t2e tune example-space`, "
                   "`t2e tune scenarios`)", err=True)
        raise typer.Exit(2)
    from talk2escape.tuning.scenarios import ScenarioError, load_scenarios
    from talk2escape.tuning.search import parse_seeds, run_study
    from talk2escape.tuning.study import StudySpec, TuneError, load_space, start_point

    cfg = build_config(config, set_)
    try:
        space_params, space_text = load_space(space)
        scenario_set = load_scenarios(scenarios_file)
        names = [s.strip() for s in scenarios.split(",") if s.strip()]
        for n in names:
            scenario_set.get(n)
        train, held = parse_seeds(train_seeds, "--train-seeds"), parse_seeds(heldout_seeds, "--heldout-seeds")
        if set(train) & set(held):
            raise TuneError(f"--train-seeds and --heldout-seeds share {sorted(set(train) & set(held))}: "
                            "held-out seeds must not be seen by the search")
        if backend not in ("cpu", "mjx"):
            raise TuneError(f"--backend {backend!r}: cpu | mjx")
        if backend == "mjx":
            try:
                from talk2escape.sim.mjx_scene import import_mjx
                import_mjx()
            except ImportError as exc:
                raise TuneError(f"--backend mjx needs the 'mjx' extra (pip install '.[mjx]'): {exc}") from None
        if objective not in ("mean", "worst-relative", "target-guarded"):
            raise TuneError(f"--objective {objective!r}: mean | worst-relative | target-guarded")
        if objective != "mean" and multi_objective:
            raise TuneError(f"--objective {objective} has one objective: drop --multi-objective")
        if guard_slack and objective != "target-guarded":
            raise TuneError(f"--guard-slack {guard_slack:g}: only with --objective target-guarded")
        if objective != "mean" and backend == "mjx":
            raise TuneError(f"--objective {objective}: --backend cpu only (the MJX rollout scores one profile)")
        points = []
        for path in start_from or []:
            if not path.is_file():
                raise TuneError(f"--start-from {path}: no such file")
            points.append(start_point(build_config(path, []), space_params, str(path)))
        spec = StudySpec(space_yaml=space_text, scenarios=names, train_seeds=train, heldout_seeds=held, start_points=points,
                         objective=objective.replace("-", "_"), guard_slack=guard_slack,
                         sampler=sampler, multi_objective=multi_objective, seed=seed, backend=backend,
                         population=population if backend == "mjx" else 16,
                         scenarios_file=str(scenarios_file.resolve()) if scenarios_file else None)
        bar = progress_bar and sys.stderr.isatty()
        # on mjx one process drives the GPU; --workers is the report's CPU re-scores
        summary = run_study(study, spec, cfg, trials, 1 if backend == "mjx" else workers, progress=bar,
                            log=lambda m: print(f"[t2e tune] {m}", file=sys.stderr, flush=True),
                            storage_url=storage_url)
        if report:
            from talk2escape.tuning.report import write_report

            rep = report_scenarios_list(report_scenarios, names, scenario_set)
            summary["report"] = write_report(study, rep, workers=workers,
                                             log=lambda m: print(f"[t2e tune] {m}", file=sys.stderr, flush=True))
    except (TuneError, ScenarioError) as exc:
        _fail(exc)
    if json_:
        print_json(summary)
    else:
        typer.echo(f"trials: {summary['trials']}; this run: {summary['this_run']}")
        if "best" in summary:
            typer.echo(f"best: trial {summary['best']['trial']} score {summary['best']['score']:.5f} "
                       f"params {summary['best']['params']}")
            typer.echo(f"-> {study}/best.yaml")
        if "report" in summary:
            typer.echo(f"-> {summary['report']['markdown']}")


def report_scenarios_list(text: Optional[str], training: list[str], scenario_set) -> list[str]:
    if text is None:
        return list(training)
    if text.strip() == "all":
        return list(scenario_set.scenarios)
    names = [s.strip() for s in text.split(",") if s.strip()]
    for n in names:
        scenario_set.get(n)
    return names


@app.command("scenarios")
def scenarios_cmd(
    scenarios_file: Optional[Path] = typer.Option(None, "--scenarios-file", help="Another scenarios YAML."),
    json_: bool = typer.Option(False, "--json", help="Print JSON (with the weights)."),
) -> None:
    """List the scored scenarios (name, kind, simulated seconds, what it does) and the score weights."""
    from talk2escape.tuning.scenarios import ScenarioError, describe, load_scenarios

    try:
        s = load_scenarios(scenarios_file)
    except ScenarioError as exc:
        _fail(exc)
    rows = describe(s)
    if json_:
        print_json({"version": s.version, "weights": s.weights, "scenarios": rows})
        return
    typer.echo(f"scenarios v{s.version}; score = sum(weight x metric), weights: "
               + ", ".join(f"{k}={v:g}" for k, v in s.weights.items()))
    for r in rows:
        secs = f"{r['seconds']:.1f} s" if r["seconds"] else "tracker"
        extra = f" (weights {r['weights_override']})" if r["weights_override"] else ""
        typer.echo(f"  {r['name']:<18} {r['kind']:<8} {secs:>8}  {r['description']}{extra}")


@app.command("example-space")
def example_space() -> None:
    """Print the shipped example search space (YAML): `t2e tune --space <(t2e tune example-space) ...`."""
    from talk2escape.tuning.study import EXAMPLE_SPACE_FILE

    typer.echo(EXAMPLE_SPACE_FILE.read_text(), nl=False)


@app.command("report")
def report_cmd(
    study: Path = typer.Option(..., "--study", help="Study folder."),
    report_scenarios: Optional[str] = typer.Option(None, "--report-scenarios", help="Comma-separated, or 'all'."),
    workers: int = typer.Option(1, "--workers", "-w", min=1, max=16),
) -> None:
    """(Re)write DIR/report: history, importances, held-out before/after table, trot plot (cached evaluations)."""

    from talk2escape.tuning.scenarios import ScenarioError, load_scenarios
    from talk2escape.tuning.study import StudyPaths, StudySpec, TuneError
    from talk2escape.tuning.report import write_report

    try:
        paths = StudyPaths(study)
        if not paths.spec.exists():
            raise TuneError(f"{study}: no tune.yaml (not a t2e tune study folder)")
        spec = StudySpec.model_validate(yaml.safe_load(paths.spec.read_text()))
        rep = report_scenarios_list(report_scenarios, spec.scenarios, load_scenarios(spec.scenarios_file))
        out = write_report(study, rep, workers=workers, log=lambda m: print(f"[t2e tune] {m}", file=sys.stderr, flush=True))
    except (TuneError, ScenarioError) as exc:
        _fail(exc)
    typer.echo(f"-> {out['markdown']}")
