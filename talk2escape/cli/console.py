"""``t2e console RUN_DIR``: the web console, read-only, over a finished run folder (a replay of its steps)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from talk2escape.cli.common import ConsoleTokenOpt


def console(
    run_dir: Path = typer.Argument(..., help="A run folder (t2e run / t2e deploy)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind (any non-loopback one requires the token)."),
    port: int = typer.Option(8765, "--port", help="TCP port (0: any free port)."),
    token: str = ConsoleTokenOpt,
) -> None:
    """Serve the console page over a finished run: every step's views, poses, prompts and the dialogue."""
    from talk2escape.console.server import ConsoleAuth, ConsoleServer, replay_hub

    try:
        hub = replay_hub(run_dir)
        auth = ConsoleAuth(host, token)
        server = ConsoleServer(hub, auth, None, host=host, port=port).start()
    except (OSError, ValueError) as exc:
        typer.echo(f"t2e console: {exc}", err=True)
        raise typer.Exit(2) from None
    typer.echo(f"console: {server.url_with_token()}  (read-only: {hub.state['steps_recorded']} steps; Ctrl-C to stop)",
               err=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        server.stop()
