"""The pages ``t2e sysid fit`` and ``t2e validate`` write: figures as embedded PNGs, tables as HTML."""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

from talk2escape.robot import go2


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return f'<img src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}"/>'


def _figure(rows: int, cols: int, w: float = 12.0, h: float = 2.2):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, cols, figsize=(w, h * rows), squeeze=False)


def trace_figure(replay, sims: dict[str, dict], window: int | None = None, joints=(0, 1, 2, 4, 5, 6)) -> str:
    """Measured vs simulated joint positions (and the trunk's pitch rate) over a few windows of the log."""
    meas = replay.measured()
    n = replay.windows.n
    w0 = len(n) // 3 if window is None else window
    rows = slice(int(n[:w0].sum()), int(n[:w0 + 3].sum()))  # three consecutive windows
    t = replay.log.t[replay.windows.covered[rows]]
    t = t - t[0]
    fig, ax = _figure(len(joints) + 1, 1)
    for i, j in enumerate(joints):
        a = ax[i, 0]
        a.plot(t, meas["q"][rows, j], "k", lw=1.5, label="robot (log)")
        for name, sim in sims.items():
            a.plot(t, sim["q"][rows, j], lw=1, label=name)
        a.set_ylabel(f"{go2.JOINT_NAMES[j].replace('_joint', '')}\nrad", fontsize=8)
    a = ax[-1, 0]
    a.plot(t, meas["base_gyro"][rows, 1], "k", lw=1.5)
    for name, sim in sims.items():
        a.plot(t, sim["base_gyro"][rows, 1], lw=1)
    a.set_ylabel("pitch rate\nrad/s", fontsize=8)
    a.set_xlabel("s (three replay windows; each restarts from the logged state)")
    ax[0, 0].legend(fontsize=8, ncol=3)
    return _png(fig)


def joint_error_figure(errors: dict[str, dict]) -> str:
    """Per-joint open-loop position RMSE, one bar group per configuration."""
    fig, ax = _figure(1, 1, h=3.0)
    a = ax[0, 0]
    names = list(go2.JOINT_NAMES)
    width = 0.8 / max(1, len(errors))
    for i, (label, e) in enumerate(errors.items()):
        vals = [e["joint_pos_rmse_rad"][n] * 1e3 for n in names]
        a.bar(np.arange(12) + i * width, vals, width, label=label)
    a.set_xticks(np.arange(12) + 0.4 - width / 2)
    a.set_xticklabels([n.replace("_joint", "") for n in names], fontsize=7, rotation=45)
    a.set_ylabel("joint position RMSE, mrad")
    a.legend(fontsize=8)
    return _png(fig)


def _fmt(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:.4g}"


def parameter_table(params: dict, truth: dict | None = None) -> str:
    head = "<tr><th>parameter</th><th>nominal</th><th>estimate</th><th>95 % interval</th>" + \
        ("<th>truth</th>" if truth else "") + "</tr>"
    rows = []
    for name, p in params.items():
        lo, hi = p["ci_low"], p["ci_high"]
        ci = (", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo, hi)) if isinstance(lo, list)
              else f"[{lo:.4g}, {hi:.4g}]")
        rows.append(f"<tr><td>{html.escape(name)}</td><td>{_fmt(p['nominal'])}</td><td>{_fmt(p['value'])}</td>"
                    f"<td>{ci}</td>" + (f"<td>{_fmt(truth[name]) if name in truth else ''}</td>" if truth else "")
                    + "</tr>")
    return f"<table>{head}{''.join(rows)}</table>"


_STYLE = ("<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse}"
          "td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px;text-align:left}h2{margin-top:1.5em}"
          "pre{background:#f6f6f6;padding:8px}</style>")


def write_page(path: Path, title: str, sections: list[tuple[str, str]]) -> Path:
    body = "".join(f"<h2>{html.escape(h)}</h2>{content}" for h, content in sections)
    path.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>{_STYLE}"
                    f"</head><body><h1>{html.escape(title)}</h1>{body}</body></html>")
    return path


def json_block(obj) -> str:
    return f"<pre>{html.escape(json.dumps(obj, indent=1))}</pre>"
