"""The paper's tables and its periodic-k figure from a report's conditions, in Markdown and LaTeX.

* Table 1: per split (R2R-CE-like ``val_unseen``, RxR-CE-like ``rxr_val_unseen``, any other), per agent
  (NavGPT, MapGPT, GTA styles), the agent without dialogue and with Talk2Escape (each trigger run):
  NE, OSR, SR, SPL, nDTW (and SDTW on RxR), Count, Rate.
* Table 2: base, + Chain-of-Thought, + Talk2Escape for the NavGPT and MapGPT styles (passive reasoning
  against dialogue).
* Table 3: the triggers side by side on the GTA style, as the paper has it (the other agents' trigger tables
  are in the report's per-group tables).
* Figure: SR against the periodic trigger's interval k, one line per agent, 95 % Wilson intervals.
* Deploy-side table: deployment campaigns (``t2e deploy`` against a bridge, its reality named, measured by the
  bridge's truth), each agent without and with Talk2Escape. The other tables are of simulated campaigns only.

Every cell is ``mean [95 % CI]`` over the episodes of its condition (the report's bootstrap); every row says
how many episodes it has. A table whose conditions were not run is left out, and the page says which.
"""

from __future__ import annotations

import math
from pathlib import Path

from talk2escape.campaign.report import HEADERS, fmt

AGENTS = ("navgpt", "mapgpt", "gta")
AGENT_NAMES = {"navgpt": "NavGPT", "mapgpt": "MapGPT", "gta": "GTA"}
SPLIT_NAMES = {"val_unseen": "R2R-CE (val_unseen)", "rxr_val_unseen": "RxR-CE (rxr_val_unseen)", "default": "built-in"}
TABLE1_METRICS = ("ne", "osr", "sr", "spl", "ndtw", "count", "rate")
PERCENT = ("osr", "sr", "spl", "ndtw", "sdtw", "rate")


def _conditions(report: dict, where: str = "simulation"):
    """The conditions of the simulated campaigns (``where="deployed"``: of the deployment campaigns)."""
    for g in report["groups"]:
        if (g.get("where", "simulation") == "simulation") == (where == "simulation"):
            for c in g["conditions"]:
                yield g, c


def _cell(c: dict, m: str) -> str:
    s = c["metrics"][m]
    if m in PERCENT:  # as the paper prints them: per cent
        lo, hi = s["ci95"]
        return f"{100 * s['mean']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"
    return fmt(s, m)


def _row_name(g: dict, c: dict) -> str:
    name = AGENT_NAMES.get(g["agent"], g["agent"])
    if g.get("reasoning") == "cot":
        name += " + CoT"
    if c["trigger"] == "none":
        return name
    k = f", k={c['periodic_every']}" if c.get("periodic_every") else ""
    return f"T2E ({c['trigger']}{k}) + {name}"


def table1(report: dict) -> dict[str, list[list[str]]]:
    """{split: rows}: agents without and with Talk2Escape (no CoT), the oracle named per row."""
    out = {}
    splits = sorted({g.get("split") for g, _ in _conditions(report)}, key=lambda s: (s not in SPLIT_NAMES, str(s)))
    for split in splits:
        metrics = TABLE1_METRICS + (("sdtw",) if split == "rxr_val_unseen" else ())
        rows = [["method", "oracle", "episodes", *[HEADERS[m] for m in metrics]]]
        for agent in AGENTS:
            for g, c in _conditions(report):
                if g.get("split") == split and g["agent"] == agent and g.get("reasoning", "none") == "none" \
                        and c["trigger"] != "periodic":
                    oracle = "-" if c["trigger"] == "none" else g["oracle"]
                    row = [_row_name(g, c), oracle, str(c["episodes"]), *[_cell(c, m) for m in metrics]]
                    if row not in rows:  # a no-dialogue baseline shared by two oracles' groups
                        rows.append(row)
        if len(rows) > 1:
            out[split] = rows
    return out


def table2(report: dict) -> list[list[str]] | None:
    """Base, + CoT, + T2E (the deviation trigger, else any) for NavGPT and MapGPT, per split."""
    rows = [["method", "split", "episodes", *[HEADERS[m] for m in ("ne", "osr", "sr", "spl", "count")]]]
    for agent in ("navgpt", "mapgpt"):
        for split in sorted({g.get("split") for g, _ in _conditions(report)}, key=str):
            found = {}
            for g, c in _conditions(report):
                if g["agent"] != agent or g.get("split") != split:
                    continue
                if c["trigger"] == "none":
                    found["cot" if g.get("reasoning") == "cot" else "base"] = (g, c)
                elif g.get("reasoning", "none") == "none" and c["trigger"] != "periodic":
                    if "t2e" not in found or c["trigger"] == "deviation":
                        found["t2e"] = (g, c)
            if "cot" not in found:
                continue
            for key in ("base", "cot", "t2e"):
                if key in found:
                    g, c = found[key]
                    rows.append([_row_name(g, c), str(split), str(c["episodes"]),
                                 *[_cell(c, m) for m in ("ne", "osr", "sr", "spl", "count")]])
    return rows if len(rows) > 1 else None


def table3(report: dict) -> list[list[str]] | None:
    """The triggers side by side on the GTA style (no CoT), one column each."""
    for g in report["groups"]:
        if g["agent"] == "gta" and g.get("reasoning", "none") == "none" and len(g["conditions"]) > 1 \
                and g.get("where", "simulation") == "simulation":
            conds = g["conditions"]
            rows = [["metric", *[c["trigger"] + (f" k={c['periodic_every']}" if c.get("periodic_every") else "")
                                 for c in conds]], ["episodes", *[str(c["episodes"]) for c in conds]]]
            for m in ("sr", "spl", "ne", "osr", "ndtw", "count", "rate"):
                rows.append([HEADERS[m], *[_cell(c, m) for c in conds]])
            return rows
    return None


def deploy_table(report: dict) -> list[list[str]] | None:
    """The deployment campaigns: each agent without and with Talk2Escape over ``t2e deploy`` against a bridge (its
    reality named), measured by the bridge's truth."""
    rows = [["method", "robot", "oracle", "episodes", *[HEADERS[m] for m in TABLE1_METRICS]]]
    for agent in AGENTS:
        for g, c in _conditions(report, "deployed"):
            if g["agent"] == agent:
                rows.append([_row_name(g, c), g["where"].removeprefix("deployed: "),
                             "-" if c["trigger"] == "none" else g["oracle"], str(c["episodes"]),
                             *[_cell(c, m) for m in TABLE1_METRICS]])
    return rows if len(rows) > 1 else None


def periodic_series(report: dict) -> dict[str, list[tuple[int, dict, int]]]:
    """{agent: [(k, SR stat, episodes), ...]} of the periodic trigger's conditions, by k."""
    out: dict[str, list] = {}
    for g, c in _conditions(report):
        if c["trigger"] == "periodic" and g.get("reasoning", "none") == "none":
            out.setdefault(g["agent"], []).append((int(c["periodic_every"]), c["metrics"]["sr"], c["episodes"]))
    return {a: sorted(v, key=lambda t: t[0]) for a, v in out.items()}


def _markdown(rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(rows[0]) + " |", "| " + " | ".join("---" for _ in rows[0]) + " |"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows[1:]])


def _latex(rows: list[list[str]], caption: str) -> str:
    def esc(t: str) -> str:
        return t.replace("%", r"\%").replace("_", r"\_").replace("&", r"\&")

    cols = "l" * len(rows[0])
    body = [" & ".join(esc(c) for c in rows[0]) + r" \\ \midrule"]
    body += [" & ".join(esc(c) for c in r) + r" \\" for r in rows[1:]]
    return "\n".join([r"\begin{table}[t]", r"\centering", r"\small", f"\\caption{{{esc(caption)}}}",
                      f"\\begin{{tabular}}{{{cols}}}", r"\toprule", *body, r"\bottomrule", r"\end{tabular}",
                      r"\end{table}", ""])


def wilson_interval(successes: float, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate: honest at a handful of episodes, where a bootstrap over
    one episode (or all successes) collapses to a point."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _figure(series: dict, out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for i, (agent, pts) in enumerate(series.items()):
        shift = 0.15 * (i - (len(series) - 1) / 2)  # agents side by side, so their intervals do not hide each other
        ks = [k + shift for k, _, _ in pts]
        sr = [100 * s["mean"] for _, s, _ in pts]
        # SR is a share of episodes: its interval is Wilson's (a bootstrap over one episode has no width)
        ci = [wilson_interval(s["mean"] * n, n) for _, s, n in pts]
        err = [[max(0.0, v - 100 * lo) for v, (lo, _) in zip(sr, ci)], [max(0.0, 100 * hi - v) for v, (_, hi) in zip(sr, ci)]]
        ax.errorbar(ks, sr, yerr=err, marker="o", capsize=3, label=f"{AGENT_NAMES.get(agent, agent)} "
                    f"({pts[0][2]} episode{'' if pts[0][2] == 1 else 's'} per k)")
    ax.set_xlabel("periodic trigger interval k (steps)")
    ax.set_ylabel("SR (%)")
    ax.set_ylim(0, 100)
    ax.set_title("SR against intervention frequency (95 % Wilson)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    name = "fig_periodic_k.png"
    fig.savefig(out / name, dpi=120)
    plt.close(fig)
    return name


def paper_tables(report: dict, out: Path) -> tuple[list[str], list[str]]:
    """The paper-format section of the report page (Markdown lines) and the files written (``paper.tex``,
    the figure)."""
    md, tex, files, missing = ["## The paper's tables", ""], [], [], []
    t1 = table1(report)
    for split, rows in t1.items():
        title = f"Table 1: {SPLIT_NAMES.get(split, split)}, without and with Talk2Escape"
        md += [f"### {title}", "", _markdown(rows), ""]
        tex.append(_latex(rows, title))
    if not t1:
        missing.append("Table 1")
    for name, rows, title in (("Table 2", table2(report), "Table 2: passive Chain-of-Thought against dialogue"),
                              ("Table 3", table3(report), "Table 3: triggers on the GTA-style agent"),
                              ("the deploy-side table", deploy_table(report),
                               "Deployed: t2e deploy against the bridge, measured by its truth")):
        if rows is None:
            missing.append(name)
            continue
        md += [f"### {title}", "", _markdown(rows), ""]
        tex.append(_latex(rows, title))
    series = periodic_series(report)
    if series:
        files.append(_figure(series, out))
        ks = sorted({k for pts in series.values() for k, _, _ in pts})
        rows = [["agent", *[f"k={k}" for k in ks]]]
        for agent, pts in series.items():
            by_k = {k: s for k, s, _ in pts}
            rows.append([AGENT_NAMES.get(agent, agent),
                         *[_cell({"metrics": {"sr": by_k[k]}}, "sr") if k in by_k else "-" for k in ks]])
        md += ["### Periodic trigger: SR against k", "", _markdown(rows), "", f"![{files[-1]}]({files[-1]})", ""]
        tex.append(_latex(rows, "SR against the periodic trigger's interval k"))
    else:
        missing.append("the periodic-k figure")
    if missing:
        md += [f"Not in these campaigns (their conditions were not run): {', '.join(missing)}.", ""]
    (out / "paper.tex").write_text("\n".join(tex) if tex else "% no paper-format table in these campaigns\n")
    files.append("paper.tex")
    return md, files
