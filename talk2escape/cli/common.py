"""Options shared by sub-commands: the configuration file and dotted overrides."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer
import yaml

from talk2escape.config import ConfigError, RunConfig, load_config

ConfigOpt = typer.Option(None, "--config", "-c", help="YAML run configuration (or a run folder).")
# options shared by the commands that run episodes (t2e run, t2e eval)
AgentOpt = typer.Option(None, "--agent", help="navgpt | mapgpt | gta")
MllmOpt = typer.Option(None, "--mllm", help="offline | openai | gemini | replay")
FaultsOpt = typer.Option(None, "--faults", help="none | mild | field")
TriggerOpt = typer.Option(None, "--trigger", help="none | repeat | deviation | hybrid | periodic | human")
DataOpt = typer.Option(None, "--data", help="R2R-CE episodes file, or a shipped split: val_unseen, rxr_val_unseen "
                                            "(default: the built-in dataset).")


def episode_overrides(agent, mllm, faults, trigger) -> dict[str, Any]:
    """The configuration fields the shared episode options set."""
    return {"navigation.agent": agent, "mllm.backend": mllm, "faults.preset": faults, "dialogue.trigger": trigger}


# the web console (--human web, t2e console)
HumanOpt = typer.Option(None, "--human", help="Where the person of the human trigger answers: terminal (default) | "
                        "web (a console page served by this run).")
ConsoleHostOpt = typer.Option(None, "--console-host", help="Address the console binds (default 127.0.0.1; any "
                              "other address requires the token).")
ConsolePortOpt = typer.Option(None, "--console-port", help="Console TCP port (default 8765; 0: any free port).")
ConsoleTokenOpt = typer.Option(None, "--console-token", envvar="T2E_CONSOLE_TOKEN", show_envvar=True,
                               help="Access token of the console (default: generated for a non-loopback address, "
                               "none on loopback). Never written to the run folder.")


def console_overrides(human, host, port) -> dict[str, Any]:
    return {"dialogue.human": human, "console.host": host, "console.port": port}


def check_human_web(cfg: RunConfig) -> None:
    """--human web answers the human trigger: refuse it with any other trigger, before anything starts."""
    if cfg.dialogue.human == "web" and cfg.dialogue.trigger != "human":
        typer.echo(f"--human web: the console answers the human trigger; this run's trigger is "
                   f"{cfg.dialogue.trigger!r} (add --trigger human)", err=True)
        raise typer.Exit(2)


def start_console_or_exit(cfg: RunConfig, run_dir: Path, instruction: str, title: str, token, estop: bool = False):
    """The live console of a run, or exit 2 naming the address that could not be used."""
    from talk2escape.console.server import start_live_console

    try:
        return start_live_console(cfg, run_dir, instruction, title=title, token=token, estop_available=estop,
                                  say=lambda line: typer.echo(line, err=True))
    except (OSError, ValueError) as exc:
        typer.echo(f"console: {exc}", err=True)
        raise typer.Exit(2) from None


SetOpt = typer.Option(
    None, "--set", help="Override a configuration field, e.g. --set camera.width=640 (repeatable)."
)


def parse_overrides(items: Optional[list[str]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise typer.BadParameter(f"--set {item!r}: expected KEY=VALUE")
        key, raw = item.split("=", 1)
        out[key.strip()] = yaml.safe_load(raw)
    return out


def build_config(config: Optional[Path], sets: Optional[list[str]], **extra: Any) -> RunConfig:
    """Configuration from file + --set + command-specific overrides; exits with a clear message."""
    overrides = parse_overrides(sets)
    overrides.update({k: v for k, v in extra.items() if v is not None})
    try:
        return load_config(config, overrides)
    except ConfigError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None


def print_json(obj: Any) -> None:
    typer.echo(json.dumps(obj, indent=2, sort_keys=False))


def preflight_mllm(cfg: RunConfig) -> None:
    """Stop before the robot moves if the configured MLLM is unreachable or its key is missing."""
    if not cfg.mllm.preflight:
        return
    from talk2escape.navigation.mllm.health import MllmUnreachableError, check_mllm

    try:
        check_mllm(cfg.mllm)
    except MllmUnreachableError as exc:
        typer.echo(f"mllm: {exc}", err=True)
        raise typer.Exit(3) from None
