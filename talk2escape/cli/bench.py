"""``t2e bench``: benchmarks that print JSON."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import ConfigOpt, SetOpt, build_config, print_json

app = typer.Typer(no_args_is_help=True)


@app.command("capture")
def capture(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    captures: int = typer.Option(20, help="Number of four-view captures."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Wall time of rendering a four-view capture (the servo travel is simulated time, reported apart)."""
    from talk2escape.bench.capture import run_capture_bench

    result = run_capture_bench(build_config(config, set_), captures)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))
