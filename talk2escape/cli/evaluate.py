"""``t2e eval``: a resumable campaign over many episodes, serial, in local processes or on Ray; grids."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import (AgentOpt, ConfigOpt, DataOpt, FaultsOpt, MllmOpt, SetOpt, TriggerOpt,
                                    build_config, episode_overrides, preflight_mllm, print_json)


def evaluate(
    out: Path = typer.Option(..., "--out", help="Campaign folder (re-run the same command to resume)."),
    episodes: Optional[str] = typer.Option(None, "--episodes", help="Comma-separated ids (default: all)."),
    data: Optional[Path] = DataOpt,
    agent: Optional[str] = AgentOpt,
    mllm: Optional[str] = MllmOpt,
    faults: Optional[str] = FaultsOpt,
    trigger: Optional[str] = TriggerOpt,
    workers: int = typer.Option(1, "--workers", "-w", min=1, help="Episodes run at once (local processes, or Ray tasks)."),
    backend: str = typer.Option("local", "--backend", help="local | ray"),
    ray_address: Optional[str] = typer.Option(None, "--ray-address", help="Ray cluster: HOST:PORT of its head, or auto (the cluster this machine is a node of); default: a local ray.init(). Nodes need no shared folder."),
    grid: Optional[Path] = typer.Option(None, "--grid", help="YAML: configuration field -> list of values; one sub-folder per condition."),
    matrix: Optional[list[str]] = typer.Option(None, "--matrix", help="KEY=V1,V2 (repeatable): a grid axis, e.g. dialogue.trigger=none,deviation."),
    progress_bar: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar with ETA on stderr."),
    json_: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Run many episodes with one configuration (or a grid of them); skips finished ones; writes summary.json."""
    from talk2escape.navigation.episodes import find_episode, load_default_episodes, load_episodes
    from talk2escape.campaign.evaluate import CampaignError, load_grid, parse_matrix, run_campaign, run_grid

    cfg = build_config(config, set_, **episode_overrides(agent, mllm, faults, trigger))
    pool = load_episodes(data) if data else load_default_episodes()
    try:
        chosen = [find_episode(pool, e.strip()) for e in episodes.split(",")] if episodes else list(pool)
    except (KeyError, ValueError) as exc:
        typer.echo(f"--episodes: {exc}", err=True)
        raise typer.Exit(2) from None
    bar = progress_bar and sys.stderr.isatty()

    def log(msg: str) -> None:
        if not bar:  # with the bar, the per-episode lines would tear it
            print(msg, file=sys.stderr, flush=True)

    try:
        axes = {}
        if grid is not None:
            axes.update(load_grid(grid))
        if matrix:
            axes.update(parse_matrix(matrix))
        if axes:
            from talk2escape.campaign.evaluate import grid_conditions

            for _, overrides in grid_conditions(axes):  # every condition's MLLM, before anything moves
                preflight_mllm(cfg.with_overrides(overrides))
            result = run_grid(cfg, chosen, out, axes, progress=log, workers=workers, backend=backend,
                              ray_address=ray_address, bar=bar)
        else:
            preflight_mllm(cfg)
            result = run_campaign(cfg, chosen, out, progress=log, workers=workers, backend=backend,
                                  ray_address=ray_address, bar=bar)
    except (CampaignError, ValueError) as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    if axes:
        if json_:
            print_json(result)
        else:
            for c in result["conditions"]:
                m = c["mean"]
                typer.echo(f"{c['name']}: {m['episodes']} episodes, SR={m.get('sr', 0):.3f} SPL={m.get('spl', 0):.3f} "
                           f"NE={m.get('ne', 0):.2f} m Count={m.get('count', 0):.2f} failed={c['failed']}"
                           f"{_memory_text(c.get('memory', {}))}")
            typer.echo(f"-> {out}/grid.json")
        return
    if json_:
        print_json({k: v for k, v in result.items() if k != "per_episode"})
    else:
        m = result["mean"]
        if not m.get("episodes"):
            typer.echo(f"no episode finished; failed: {len(result['failed'])} -> {out}/summary.json")
            return
        typer.echo(f"{m['episodes']} episodes: SR={m['sr']:.3f} OSR={m['osr']:.3f} SPL={m['spl']:.3f} "
                   f"NE={m['ne']:.2f} m nDTW={m['ndtw']:.3f} Count={m['count']:.2f} failed={len(result['failed'])}"
                   f"{_memory_text(result.get('memory', {}))} -> {out}/summary.json")


def _memory_text(memory: dict) -> str:
    """`` peak RSS/worker max=612 mean=540 MiB`` (from summary.json's memory), or nothing without worker.json."""
    if not memory.get("workers"):
        return ""
    return f" peak RSS/worker max={memory['peak_rss_mb_max']:.0f} mean={memory['peak_rss_mb_mean']:.0f} MiB"
