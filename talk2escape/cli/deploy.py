"""``t2e deploy``: the field deployment, on the real Go2 or on `t2e sim serve`, over DDS."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import (AgentOpt, ConfigOpt, ConsoleHostOpt, ConsolePortOpt, ConsoleTokenOpt, HumanOpt,
                                    MllmOpt, SetOpt, TriggerOpt, build_config, check_human_web, console_overrides,
                                    print_json, start_console_or_exit)


def _parse_goal(text: Optional[str]):
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise typer.BadParameter(f"--goal {text!r}: expected X,Y in metres (x forward, y left of the start)") from None
    return (x, y)


def deploy(
    network: str = typer.Option(..., "--network", help="Network interface to the robot (e.g. enp2s0; lo for a "
                                "simulator on this machine)."),
    domain_id: int = typer.Option(0, "--domain-id", help="DDS domain id (the Go2 uses 0)."),
    instruction: str = typer.Option(..., "--instruction", help="The navigation instruction."),
    mode: Optional[str] = typer.Option(None, "--mode", help="lowlevel (our MPC over rt/lowcmd) | sport "
                                       "(SportClient.Move to the Go2's own controller)."),
    mllm: Optional[str] = MllmOpt,
    agent: Optional[str] = AgentOpt,
    trigger: Optional[str] = TriggerOpt,
    max_steps: Optional[int] = typer.Option(None, "--max-steps", help="Reasoning steps before the run ends."),
    goal: Optional[str] = typer.Option(None, "--goal", help="X,Y: the goal in metres from where the robot stands "
                                       "(x forward, y left), measured on site; needed by Deviation/Hybrid and the "
                                       "oracle."),
    hints: str = typer.Option("human", "--hints", help="Who answers the robot's questions: human (this terminal) | "
                              "oracle (straight-line hint from the estimate; needs --goal)."),
    auto_recover: bool = typer.Option(False, "--auto-recover", help="After a fall, get up again (recovery stand) "
                                      "and go on; without it a fall damps the motors and ends the run."),
    human_: Optional[str] = HumanOpt,
    console_host: Optional[str] = ConsoleHostOpt,
    console_port: Optional[int] = ConsolePortOpt,
    console_token: Optional[str] = ConsoleTokenOpt,
    out: Optional[Path] = typer.Option(None, "--out", help="Run folder (default runs/<time>_deploy_<trigger>)."),
    json_: bool = typer.Option(False, "--json", help="Print steps, stop_called, exit_reason, run_dir as JSON."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Run one Talk2Escape episode on a Go2 over DDS: pre-flight, stand up, navigate, sit down.

    Exit status: 0 done; 1 the watchdog damped the motors (the message names the cause); 2 refused before
    anything moved (bad option, pre-flight); 130 interrupted (Ctrl-C/SIGTERM: the robot sat down)."""
    from talk2escape.robot.unitree_dds import DdsError
    from talk2escape.mission.deploy import DeployError, Deployment, PreflightError

    cfg = build_config(config, set_, **{"deploy.mode": mode, "mllm.backend": mllm, "navigation.agent": agent,
                                        "dialogue.trigger": trigger, "navigation.max_steps": max_steps,
                                        "deploy.auto_recover": True if auto_recover else None,
                                        **console_overrides(human_, console_host, console_port)})
    check_human_web(cfg)
    if cfg.dialogue.human == "web" and hints != "human":
        typer.echo("--human web: the console is where the person answers; drop --hints oracle", err=True)
        raise typer.Exit(2)
    goal_xy = _parse_goal(goal)
    run_dir = out or Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}_deploy_{cfg.dialogue.trigger}"
    human, session = None, None
    if hints == "human" and cfg.dialogue.human == "web":
        # the console's E-stop damps through the watchdog's path (Deployment wires it to the robot)
        session = start_console_or_exit(cfg, run_dir, instruction, "deploy", console_token, estop=True)
        human = session.desk
    elif hints == "human":
        from talk2escape.dialogue.human import HumanChannel

        # questions go to stderr so that --json output on stdout stays one clean object
        human = HumanChannel(stdout=sys.stderr, timeout_s=cfg.dialogue.human_timeout_s,
                             intervene_timeout_s=cfg.dialogue.human_poll_timeout_s)

    def progress(msg: str) -> None:
        print(f"[t2e deploy] {msg}", file=sys.stderr, flush=True)

    try:
        outcome = Deployment(cfg, network, domain_id, instruction, run_dir, goal=goal_xy, hints=hints, human=human,
                             progress=progress, console=session).run()
    except (DeployError, PreflightError, DdsError) as exc:
        typer.echo(f"t2e deploy: {exc}", err=True)
        typer.echo("t2e deploy: stopped (motors damped)" if getattr(exc, "moved", False) else
                   "t2e deploy: nothing moved", err=True)
        _exit(2)
    if session is not None:
        session.finish(outcome.metrics)
    if json_:
        print_json(outcome.as_json())
    else:
        typer.echo(f"deploy: {outcome.metrics.get('steps')} steps, exit: {outcome.exit_reason} -> {outcome.run_dir}")
    code = 0
    if outcome.safety_stop:
        typer.echo(f"t2e deploy: {outcome.exit_reason}", err=True)
        code = 1
    elif outcome.interrupted:
        code = 130
    elif outcome.failed:
        typer.echo(f"t2e deploy: {outcome.exit_reason}", err=True)
        code = 1
    _exit(code)


def _exit(code: int) -> None:
    """Leave without the interpreter's teardown: everything is written and the controller has stopped, and
    CycloneDDS' Python threads can hang the teardown of a process whose peer vanished."""
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
