"""``t2e data``: worlds and episodes (filled in by the worlds layer)."""

from __future__ import annotations

import typer

app = typer.Typer(no_args_is_help=True)
