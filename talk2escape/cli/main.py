"""The ``t2e`` command. Sub-commands import their heavy dependencies lazily so ``--help`` is fast."""

from __future__ import annotations

import typer

from talk2escape.cli import bench, data, payload, sim, sysid, tune
from talk2escape.cli.console import console
from talk2escape.cli.evaluate import evaluate
from talk2escape.cli.deploy import deploy
from talk2escape.cli.report import report
from talk2escape.cli.run import run
from talk2escape.cli.validate import validate

app = typer.Typer(
    help="talk2escape: Unitree Go2 vision-and-language navigation with proactive dialogue.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(sim.app, name="sim", help="Simulator tools: export the scene, render views, videos.")
app.add_typer(bench.app, name="bench", help="Benchmarks that print JSON.")
app.add_typer(data.app, name="data", help="Worlds and R2R-CE-format episodes.")
app.add_typer(payload.app, name="payload", help="The servo camera on the robot, served over DDS.")
app.add_typer(sysid.app, name="sysid", help="System identification: excite the robot, fit the model to its logs.")
app.add_typer(tune.app, name="tune", help="Controller tuning: an Optuna search against scored scenarios.")
app.command("run")(run)
app.command("eval")(evaluate)
app.command("report")(report)
app.command("deploy")(deploy)
app.command("console")(console)
app.command("validate")(validate)


if __name__ == "__main__":  # pragma: no cover
    app()
