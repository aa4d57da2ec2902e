"""``t2e run``: one Talk2Escape episode, end to end, with a run folder."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import (AgentOpt, ConfigOpt, ConsoleHostOpt, ConsolePortOpt, ConsoleTokenOpt, DataOpt,
                                    FaultsOpt, HumanOpt, MllmOpt, SetOpt, TriggerOpt, build_config, check_human_web,
                                    console_overrides, episode_overrides, preflight_mllm, print_json,
                                    start_console_or_exit)


# The quick start: built-in episode 2 under field faults, where the MapGPT-style agent takes the wrong one of two
# look-alike bedrooms, the deviation monitor fires, it asks, and the guide's answer (along the walkable path: the
# geodesic oracle) brings it to the goal
# (with --trigger none the same episode fails). Used where neither the command line nor a -c file says otherwise.
QUICK_START = {"navigation.agent": "mapgpt", "faults.preset": "field", "dialogue.trigger": "deviation",
               "dialogue.oracle": "geodesic"}
QUICK_START_EPISODE = "2"


def run(
    episode: str = typer.Option(QUICK_START_EPISODE, "--episode", "-e", help="Episode id in the dataset."),
    agent: Optional[str] = AgentOpt,
    mllm: Optional[str] = MllmOpt,
    faults: Optional[str] = FaultsOpt,
    trigger: Optional[str] = TriggerOpt,
    human_: Optional[str] = HumanOpt,
    console_host: Optional[str] = ConsoleHostOpt,
    console_port: Optional[int] = ConsolePortOpt,
    console_token: Optional[str] = ConsoleTokenOpt,
    replay_from: Optional[Path] = typer.Option(None, "--replay-from", help="Run folder to replay (with --mllm replay)."),
    data: Optional[Path] = DataOpt,
    out: Optional[Path] = typer.Option(None, "--out", help="Run folder (default: runs/<time>_ep<ID>_<trigger>)."),
    json_: bool = typer.Option(False, "--json", help="Print one JSON object with the metrics."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Run one episode: the Go2 walks under MPC, the MLLM picks waypoints, the dialogue rescues it.

    Without options: the quick start (built-in episode 2, MapGPT-style agent, field faults, deviation trigger,
    geodesic oracle),
    where the robot gets lost, asks, and is brought to the goal; add --trigger none to watch it fail alone."""
    from talk2escape.navigation.episodes import (EpisodeFormatError, UnknownSceneError, find_episode,
                                                 load_default_episodes, load_episodes)
    from talk2escape.navigation.mllm.prompt import MllmError
    from talk2escape.mission.episode import EpisodeRunner

    named = {s.split("=", 1)[0].strip() for s in set_ or []}
    quick = {} if config is not None or data is not None or replay_from is not None else {
        k: v for k, v in QUICK_START.items() if k not in named}
    extra = {**quick, **{k: v for k, v in episode_overrides(agent, mllm, faults, trigger).items() if v is not None},
             "mllm.replay_from": str(replay_from) if replay_from else None,
             **console_overrides(human_, console_host, console_port)}
    if mllm == "replay" and replay_from is None:
        typer.echo("--mllm replay needs --replay-from RUN_DIR", err=True)
        raise typer.Exit(2)
    if replay_from is not None and config is None and (replay_from / "config.yaml").exists():
        config = replay_from / "config.yaml"  # a replay reproduces the recorded run's configuration
        extra["mllm.backend"] = "replay"
    cfg = build_config(config, set_, **extra)
    check_human_web(cfg)
    try:
        episodes = load_episodes(data) if data else load_default_episodes()
        ep = find_episode(episodes, episode)
    except (EpisodeFormatError, KeyError, FileNotFoundError, ValueError) as exc:
        typer.echo(f"episode: {exc}", err=True)
        raise typer.Exit(2) from None
    preflight_mllm(cfg)  # before any run folder or robot exists
    run_dir = out or Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}_ep{ep.episode_id}_{cfg.dialogue.trigger}"
    human, session = None, None
    if cfg.dialogue.trigger == "human" and cfg.dialogue.human == "web":
        session = start_console_or_exit(cfg, run_dir, ep.text, f"episode {ep.episode_id}", console_token)
        human = session.desk
    elif cfg.dialogue.trigger == "human":
        from talk2escape.dialogue.human import HumanChannel

        # questions go to stderr so that --json output on stdout stays one clean object
        human = HumanChannel(stdout=sys.stderr, timeout_s=cfg.dialogue.human_timeout_s,
                             intervene_timeout_s=cfg.dialogue.human_poll_timeout_s)

    def progress(msg: str) -> None:
        print(f"[t2e run ep{ep.episode_id}] {msg}", file=sys.stderr, flush=True)

    try:
        runner = EpisodeRunner(cfg, ep, run_dir, human=human, progress=progress,
                               observer=session.observer if session is not None else None)
    except UnknownSceneError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    except ValueError as exc:  # a configuration this run cannot carry out, refused before anything moves
        typer.echo(f"configuration: {exc}", err=True)
        raise typer.Exit(2) from None
    try:
        outcome = runner.run(handle_signals=True)
        if session is not None:
            session.finish(outcome.metrics)
    except UnknownSceneError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    except MllmError as exc:
        typer.echo(f"mllm: {exc}", err=True)
        raise typer.Exit(3) from None
    m = outcome.metrics
    if json_:
        print_json(m)
    else:
        from talk2escape.mission.summary import episode_summary

        typer.echo(episode_summary(m, run_dir))
    if m.get("status") == "interrupted":
        typer.echo(f"t2e run: {m.get('exit_reason')}: metrics as far as it got in {run_dir}/metrics.json", err=True)
        raise typer.Exit(130)
