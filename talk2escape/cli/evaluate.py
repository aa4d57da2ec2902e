"""``t2e eval``: a resumable campaign over many episodes."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import (AgentOpt, ConfigOpt, DataOpt, FaultsOpt, MllmOpt, SetOpt, TriggerOpt,
                                    build_config, episode_overrides, print_json)


def evaluate(
    out: Path = typer.Option(..., "--out", help="Campaign folder (re-run the same command to resume)."),
    episodes: Optional[str] = typer.Option(None, "--episodes", help="Comma-separated ids (default: all)."),
    data: Optional[Path] = DataOpt,
    agent: Optional[str] = AgentOpt,
    mllm: Optional[str] = MllmOpt,
    faults: Optional[str] = FaultsOpt,
    trigger: Optional[str] = TriggerOpt,
    json_: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Run many episodes with one configuration; skips finished ones; writes summary.json."""
    from talk2escape.navigation.episodes import find_episode, load_default_episodes, load_episodes
    from talk2escape.runner.campaign import run_campaign

    cfg = build_config(config, set_, **episode_overrides(agent, mllm, faults, trigger))
    pool = load_episodes(data) if data else load_default_episodes()
    try:
        chosen = [find_episode(pool, e.strip()) for e in episodes.split(",")] if episodes else list(pool)
    except (KeyError, ValueError) as exc:
        typer.echo(f"--episodes: {exc}", err=True)
        raise typer.Exit(2) from None
    try:
        summary = run_campaign(cfg, chosen, out, progress=lambda m: print(m, file=sys.stderr, flush=True))
    except ValueError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    if json_:
        print_json({k: v for k, v in summary.items() if k != "per_episode"})
    else:
        m = summary["mean"]
        typer.echo(f"{m['episodes']} episodes: SR={m['sr']:.3f} OSR={m['osr']:.3f} SPL={m['spl']:.3f} "
                   f"NE={m['ne']:.2f} m nDTW={m['ndtw']:.3f} Count={m['count']:.2f} -> {out}/summary.json")
