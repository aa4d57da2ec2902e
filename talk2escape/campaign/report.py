"""``t2e report``: the paper's tables and figures from campaign folders, with bootstrap CIs.

Inputs are campaign folders (``t2e eval --out``) or grid folders (``t2e eval --grid``: every condition
sub-folder). Each campaign is one condition, read from its ``config.yaml``: agent, trigger, faults,
oracle, MLLM. Campaigns that differ only in the trigger form a group; the group's ``trigger=none``
campaign is its no-dialogue baseline.

* Table 1 shape: per agent, no dialogue vs Talk2Escape (each trigger): NE, OSR, SR, SPL, nDTW, SDTW,
  Count, Rate, each ``mean [95 % CI]``, plus the paired differences in SR and SPL against the
  baseline on the same episodes.
* Table 3 shape: the triggers side by side (columns), per group.
* Figures: SR and SPL per trigger with the intervention rate (``fig_triggers.png``); per-episode paired
  SR change against no dialogue (``fig_paired_sr.png``).

Confidence intervals are 95 % percentile bootstraps over episodes (10,000 resamples, seeded), on every
mean and on every paired difference. Pairing needs the same episodes on both sides: a campaign
pair whose episode sets differ is refused with the missing episodes named. Episodes that failed (a dead
worker, an MLLM that stopped answering) are not episodes of a condition and are listed apart.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from talk2escape.config import RunConfig

METRICS = ("ne", "osr", "sr", "spl", "ndtw", "sdtw", "count", "rate")
HEADERS = {"ne": "NE", "osr": "OSR", "sr": "SR", "spl": "SPL", "ndtw": "nDTW", "sdtw": "SDTW",
           "count": "Count", "rate": "Rate"}
BOOTSTRAP_SAMPLES = 10_000
TRIGGER_ORDER = ("none", "repeat", "deviation", "hybrid", "periodic", "human")


class ReportError(ValueError):
    """The campaigns cannot be reported as asked (missing folders, unpaired episode sets)."""


@dataclass
class Campaign:
    folder: Path
    cfg: RunConfig
    rows: dict[str, dict]  # episode id (str) -> metrics
    failed: list[str] = field(default_factory=list)

    @property
    def agent(self) -> str:
        return self.cfg.navigation.agent

    @property
    def trigger(self) -> str:
        return self.cfg.dialogue.trigger

    @property
    def reasoning(self) -> str:
        return self.cfg.navigation.reasoning

    @property
    def periodic_every(self) -> int | None:
        return self.cfg.dialogue.periodic_every if self.trigger == "periodic" else None

    @property
    def split(self) -> str:
        """The shipped split these episodes come from (by episode id and house), else ``custom``."""
        return split_of(self.rows)

    @property
    def where(self) -> str:
        """``simulation``, or ``deployed: REALITY`` for a deployment campaign (``t2e validate --campaign`` without
        --calibrated: episodes driven by t2e deploy against a bridge, measured by its truth)."""
        marker = self.folder / "deployment.json"
        return f"deployed: {json.loads(marker.read_text()).get('reality')}" if marker.exists() else "simulation"

    @property
    def group(self) -> tuple[str, str, str, str, str, str, str]:
        """Everything but the trigger: campaigns of one group are compared with each other."""
        c = self.cfg
        return (c.navigation.agent, c.faults.preset, c.dialogue.oracle, c.mllm.backend, self.split, self.reasoning,
                self.where)

    @property
    def condition(self) -> tuple:
        """What makes a campaign a condition of its own: its group, trigger and (periodic) interval."""
        return (*self.group, self.trigger, self.periodic_every)

    @property
    def label(self) -> str:
        base = self.agent + (" + CoT" if self.reasoning == "cot" else "") + (
            " deployed" if self.where != "simulation" else "")
        if self.trigger == "none":
            return f"{base} / no dialogue"
        k = f" k={self.periodic_every}" if self.periodic_every is not None else ""
        return f"{base} / T2E-{self.trigger}{k}"

    def values(self, metric: str, ids: Sequence[str] | None = None) -> np.ndarray:
        ids = sorted(self.rows, key=_id_key) if ids is None else ids
        return np.array([float(self.rows[i][metric]) for i in ids])


def split_of(rows: dict[str, dict]) -> str:
    """The shipped split whose episodes (id and house) these metrics rows are; ``custom`` if none."""
    from talk2escape.navigation.episodes import SHIPPED_SPLITS, load_episodes, shipped_split_path

    pairs = {(str(m.get("episode_id")), m.get("scene_id")) for m in rows.values()}
    for name in SHIPPED_SPLITS:
        if name not in _SPLIT_EPISODES:
            path = shipped_split_path(name)
            _SPLIT_EPISODES[name] = ({(str(e.episode_id), e.scene_id) for e in load_episodes(path)}
                                     if path.exists() else set())
        if pairs <= _SPLIT_EPISODES[name]:
            return name
    return "custom"


_SPLIT_EPISODES: dict[str, set] = {}


def _id_key(i: str):
    return (0, int(i), "") if str(i).isdigit() else (1, 0, str(i))


def load_campaign(folder: Path) -> Campaign:
    from talk2escape.campaign.evaluate import FAILED_FILE, read_done

    folder = Path(folder)
    if not (folder / "config.yaml").exists():
        raise ReportError(f"{folder}: not a campaign folder (no config.yaml)")
    cfg = RunConfig.load(folder / "config.yaml")
    rows, failed = {}, []
    for ep_dir in sorted(folder.glob("ep*")):
        m = read_done(ep_dir)
        if m is not None:
            rows[str(m["episode_id"])] = m
        elif (ep_dir / FAILED_FILE).exists() or (ep_dir / "metrics.json").exists():
            failed.append(ep_dir.name[2:])
    if not rows:
        raise ReportError(f"{folder}: no finished episode")
    return Campaign(folder, cfg, rows, failed)


def expand_folders(folders: Sequence[Path]) -> list[Path]:
    """Campaign folders, with a grid folder (grid.json) replaced by its condition folders."""
    out = []
    for f in map(Path, folders):
        if (f / "grid.json").exists():
            out += [Path(c["folder"]) if Path(c["folder"]).is_absolute() else f / c["name"]
                    for c in json.loads((f / "grid.json").read_text())["conditions"]]
        elif f.is_dir():
            out.append(f)
        else:
            raise ReportError(f"{f}: no such campaign folder")
    return out


# ---- statistics ----------------------------------------------------------------------------------
def bootstrap_ci(values: np.ndarray, samples: int = BOOTSTRAP_SAMPLES, seed: int = 0,
                 level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean of ``values`` (resampled over episodes)."""
    v = np.asarray(values, float)
    if len(v) == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), size=(samples, len(v)))].mean(axis=1)
    a = (1.0 - level) / 2.0
    return float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


def stat(values: np.ndarray, seed: int = 0) -> dict:
    lo, hi = bootstrap_ci(values, seed=seed)
    return {"mean": float(np.mean(values)), "ci95": [lo, hi], "n": int(len(values))}


def check_paired(a: Campaign, b: Campaign) -> list[str]:
    """The shared episode ids of two campaigns, or a ReportError naming what is missing where."""
    sa, sb = set(a.rows), set(b.rows)
    if sa != sb:
        only_a, only_b = sorted(sa - sb, key=_id_key), sorted(sb - sa, key=_id_key)
        raise ReportError(
            f"cannot pair {a.folder} and {b.folder}: their episode sets differ; "
            f"missing in {b.folder}: {only_a or 'none'}; missing in {a.folder}: {only_b or 'none'}")
    return sorted(sa, key=_id_key)


def fmt(s: dict, metric: str) -> str:
    digits = 2 if metric in ("ne", "count") else 3
    lo, hi = s["ci95"]
    return f"{s['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


# ---- the report ----------------------------------------------------------------------------------
def build_report(folders: Sequence[Path]) -> dict:
    campaigns = [load_campaign(f) for f in expand_folders(folders)]
    seen: dict[tuple, Path] = {}
    for c in campaigns:
        key = c.condition
        if key in seen:
            raise ReportError(f"{c.folder} and {seen[key]} are the same condition ({c.label}); report one of them")
        seen[key] = c.folder
    groups: dict[tuple, list[Campaign]] = {}
    for c in campaigns:
        groups.setdefault(c.group, []).append(c)
    # without dialogue the oracle is never asked: one no-dialogue campaign is the baseline of every oracle
    nones = [c for c in campaigns if c.trigger == "none"]
    for group, members in groups.items():
        if not any(c.trigger == "none" for c in members):
            shared = [c for c in nones if (c.group[0], c.group[1], *c.group[3:]) == (group[0], group[1], *group[3:])]
            if len(shared) == 1:
                members.append(shared[0])
    report = {"groups": []}
    for group, members in groups.items():
        members.sort(key=lambda c: (TRIGGER_ORDER.index(c.trigger) if c.trigger in TRIGGER_ORDER else 99,
                                    c.periodic_every or 0))
        base = next((c for c in members if c.trigger == "none"), None)
        entry = {"agent": group[0], "faults": group[1], "oracle": group[2], "mllm": group[3], "split": group[4],
                 "reasoning": group[5], "where": group[6], "conditions": []}
        for c in members:
            cond = {"label": c.label, "trigger": c.trigger, "periodic_every": c.periodic_every,
                    "folder": str(c.folder), "episodes": len(c.rows),
                    "failed": c.failed, "metrics": {m: stat(c.values(m)) for m in METRICS}}
            if base is not None and c is not base:
                ids = check_paired(base, c)
                cond["paired_vs_no_dialogue"] = {
                    m: stat(c.values(m, ids) - base.values(m, ids)) for m in ("sr", "spl", "ne", "osr")}
                cond["paired_sr_change"] = dict(zip(ids, (c.values("sr", ids) - base.values("sr", ids)).tolist()))
            entry["conditions"].append(cond)
        report["groups"].append(entry)
    return report


def _group_title(g: dict) -> str:
    cot = ", CoT" if g.get("reasoning") == "cot" else ""
    where = f", {g['where']}" if g.get("where", "simulation") != "simulation" else ""
    return (f"agent {g['agent']}{cot}, split {g.get('split')}, faults {g['faults']}, oracle {g['oracle']}, "
            f"MLLM {g['mllm']}{where}")


def table1_rows(report: dict) -> list[list[str]]:
    head = ["condition", "episodes", *[HEADERS[m] for m in METRICS], "ΔSR (paired)", "ΔSPL (paired)"]
    rows = [head]
    for g in report["groups"]:
        for c in g["conditions"]:
            p = c.get("paired_vs_no_dialogue")
            rows.append([f"{c['label']} ({g['faults']}, {g['oracle']})", str(c["episodes"]),
                         *[fmt(c["metrics"][m], m) for m in METRICS],
                         fmt(p["sr"], "sr") if p else "", fmt(p["spl"], "spl") if p else ""])
    return rows


def table3_rows(g: dict) -> list[list[str]]:
    conds = g["conditions"]
    rows = [["metric", *[c["trigger"] + (f" k={c['periodic_every']}" if c.get("periodic_every") else "") for c in conds]]]
    for m in ("sr", "spl", "ne", "osr", "ndtw", "count", "rate"):
        rows.append([HEADERS[m], *[fmt(c["metrics"][m], m) for c in conds]])
    return rows


def _markdown_table(rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(rows[0]) + " |", "| " + " | ".join("---" for _ in rows[0]) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join(lines)


def _plots(report: dict, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    groups = report["groups"]
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 4), squeeze=False)
    for ax, g in zip(axes[0], groups):
        conds = g["conditions"]
        x = np.arange(len(conds))
        for k, (m, colour) in enumerate((("sr", "tab:blue"), ("spl", "tab:orange"))):
            means = [c["metrics"][m]["mean"] for c in conds]
            err = np.array([[c["metrics"][m]["mean"] - c["metrics"][m]["ci95"][0],
                             c["metrics"][m]["ci95"][1] - c["metrics"][m]["mean"]] for c in conds]).T
            ax.bar(x + (k - 0.5) * 0.38, means, 0.38, yerr=err, capsize=3, label=HEADERS[m], color=colour)
        ax2 = ax.twinx()
        ax2.plot(x, [c["metrics"]["rate"]["mean"] for c in conds], "k.--", label="intervention rate")
        ax2.set_ylabel("interventions per step")
        ax2.set_ylim(0, max(0.05, 1.2 * max(c["metrics"]["rate"]["mean"] for c in conds)))
        ax.set_xticks(x, [c["trigger"] for c in conds])
        ax.set_ylim(0, 1)
        ax.set_title(f"{g['agent']} ({g['faults']}, {g['oracle']})", fontsize=10)
        ax.legend(loc="upper left", fontsize=8)
        ax2.legend(loc="upper right", fontsize=8)
    fig.suptitle("SR and SPL per trigger (95 % bootstrap CI) with intervention rate")
    fig.tight_layout()
    fig.savefig(out / "fig_triggers.png", dpi=120)
    plt.close(fig)
    files.append("fig_triggers.png")

    paired = [(g, c) for g in groups for c in g["conditions"] if "paired_sr_change" in c]
    if paired:
        fig, ax = plt.subplots(figsize=(max(5, 1.4 * len(paired) + 2), 4))
        rng = np.random.default_rng(0)
        for i, (g, c) in enumerate(paired):
            d = np.array(list(c["paired_sr_change"].values()))
            ax.scatter(i + rng.uniform(-0.15, 0.15, len(d)), d + rng.uniform(-0.04, 0.04, len(d)), s=12, alpha=0.6)
            s = c["paired_vs_no_dialogue"]["sr"]
            ax.errorbar(i + 0.3, s["mean"], yerr=[[s["mean"] - s["ci95"][0]], [s["ci95"][1] - s["mean"]]],
                        fmt="ks", capsize=4)
        ax.axhline(0, color="grey", lw=0.8)
        ax.set_xticks(range(len(paired)), [f"{g['agent']}\n{c['trigger']}" for g, c in paired])
        ax.set_ylabel("SR change per episode vs no dialogue")
        ax.set_ylim(-1.2, 1.2)
        ax.set_title("Per-episode paired SR change (squares: mean, 95 % CI)")
        fig.tight_layout()
        fig.savefig(out / "fig_paired_sr.png", dpi=120)
        plt.close(fig)
        files.append("fig_paired_sr.png")
    return files


def write_report(folders: Sequence[Path], out: Path, sections: Sequence = ()) -> dict:
    """The report page, tables and figures into ``out``; ``sections``: more page sections, each
    ``(report, out) -> (Markdown lines, files written)`` (the paper's tables: ``campaign.paper.paper_tables``)."""
    report = build_report(folders)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t1 = table1_rows(report)
    with open(out / "table1.csv", "w", newline="") as f:
        csv.writer(f).writerows(t1)
    md = ["# Campaign report", "",
          "Means over episodes with 95 % percentile-bootstrap confidence intervals "
          f"({BOOTSTRAP_SAMPLES} resamples); paired differences on the same episodes.", "",
          "## Table 1: no dialogue vs Talk2Escape", "", _markdown_table(t1), ""]
    for k, g in enumerate(report["groups"]):
        t3 = table3_rows(g)
        with open(out / f"table3_{k}.csv", "w", newline="") as f:
            csv.writer(f).writerows(t3)
        md += [f"## Table 3: triggers side by side ({_group_title(g)})", "", _markdown_table(t3), ""]
        failed = {c["trigger"]: c["failed"] for c in g["conditions"] if c["failed"]}
        if failed:
            md += [f"Failed episodes (not counted): {failed}", ""]
    figures = _plots(report, out)
    for section in sections:
        lines, files = section(report, out)
        md += lines
        figures += files
    md += ["## Figures", ""] + [f"![{f}]({f})" for f in figures if f.endswith(".png")] + [""]
    (out / "report.md").write_text("\n".join(md))
    report["files"] = sorted(p.name for p in out.iterdir())
    (out / "report.json").write_text(json.dumps(report, indent=2))
    return report
