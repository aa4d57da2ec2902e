"""``t2e report``: the paper's tables (Markdown, CSV, JSON) and figures (PNG) from campaign folders."""

from __future__ import annotations

from pathlib import Path

import typer


def report(
    campaigns: list[Path] = typer.Argument(..., help="Campaign folders (t2e eval --out) or grid folders."),
    out: Path = typer.Option(..., "--out", help="Folder for report.md, table1.csv, table3_*.csv, report.json, fig_*.png."),
) -> None:
    """Table 1 (no dialogue vs Talk2Escape per agent), Table 3 (triggers side by side), Figure-3-style
    plots, and the paper's tables in its format (Markdown and paper.tex: Table 1 per split, Table 2 CoT
    against dialogue, Table 3 on GTA, SR against the periodic interval k); 95 % bootstrap CIs throughout."""
    from talk2escape.config import ConfigError
    from talk2escape.campaign.paper import paper_tables
    from talk2escape.campaign.report import ReportError, write_report

    try:
        result = write_report(campaigns, out, sections=(paper_tables,))
    except (ReportError, ConfigError) as exc:
        typer.echo(f"report: {exc}", err=True)
        raise typer.Exit(2) from None
    n = sum(len(g["conditions"]) for g in result["groups"])
    typer.echo(f"{n} conditions in {len(result['groups'])} groups -> {out}/report.md")
