"""The report of a ``t2e tune`` study: DIR/report/{report.md, history.png, importance.png, trot.png, heldout.json}.

The before/after table runs the base configuration ("default") and ``best.yaml`` ("best") on every
report scenario under the study's held-out seeds, which the search never saw; each evaluation is cached
in ``heldout.json`` as soon as it ends, so a killed report resumes. The goal check is the issue's: the
first training scenario's mean score improves by at least 20 % with no fall anywhere and no other
scenario's score worse by more than 5 %.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import yaml

from talk2escape.config import RunConfig
from talk2escape.tuning.search import GUARD_PENALTY, best_trials
from talk2escape.tuning.study import StudyPaths, StudySpec, TuneError, load_study

TABLE_METRICS = ("vx_rmse", "vy_rmse", "wz_rmse", "peak_roll", "peak_pitch", "energy_per_m", "slip_m", "mpc_ms")
GOAL_IMPROVEMENT, GOAL_WORSE = 0.20, 0.05


def _evaluate(task: dict) -> dict:
    """One held-out evaluation (runs in a worker process); saves the trajectory when asked (trot plot)."""
    from talk2escape.tuning.scenarios import load_scenarios, run_scenario

    cfg = RunConfig.from_dict(task["cfg"])
    r = run_scenario(cfg, task["scenario"], task["seed"], load_scenarios(task["scenarios_file"]))
    tr = r.pop("trajectory")
    if task.get("save"):
        np.savez_compressed(task["save"], t=tr.t, cmd=tr.cmd, vel=tr.vel, fell=tr.fell)
    return {"key": task["key"], **r}


def heldout_results(root: Path, spec: StudySpec, configs: dict[str, RunConfig], scenarios: Sequence[str],
                    trot: str | None, workers: int, log: Callable[[str], None]) -> dict[str, dict]:
    out_dir = root / "report"
    out_dir.mkdir(parents=True, exist_ok=True)
    cache_path = out_dir / "heldout.json"
    cache: dict[str, dict] = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    from talk2escape.tuning.scenarios import load_scenarios

    scenario_set = load_scenarios(spec.scenarios_file)
    digests = {label: json.dumps(cfg.model_dump(mode="json"), sort_keys=True) for label, cfg in configs.items()}
    first_seed = spec.heldout_seeds[0]
    # a scenario the seed does not change runs under the first held-out seed only; that run stands for the others
    seedless = [name for name in scenarios if not scenario_set.get(name).seeded]
    tasks = []
    for label, cfg in configs.items():
        for name in scenarios:
            for seed in (spec.heldout_seeds if name not in seedless else [first_seed]):
                key = f"{label}/{name}/{seed}"
                save = str(out_dir / f"trot_{label}.npz") if name == trot and seed == spec.heldout_seeds[0] else None
                hit = cache.get(key)
                if hit is not None and hit.get("config") == digests[label] and (save is None or Path(save).exists()):
                    continue
                tasks.append({"key": key, "cfg": cfg.model_dump(mode="json"), "scenario": name, "seed": seed,
                              "scenarios_file": spec.scenarios_file, "save": save, "label": label})
    if tasks:
        log(f"held-out evaluations: {len(tasks)} to run ({len(cache)} cached), {workers} worker(s)")

    def keep(r: dict) -> None:
        label = r["key"].split("/")[0]
        cache[r["key"]] = {**r, "config": digests[label]}
        cache_path.write_text(json.dumps(cache))
        log(f"  {r['key']}: score {r['score']:.4f}{' FELL' if r['metrics']['fall'] else ''}")

    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            keep(_evaluate(t))
    else:
        with mp.get_context("spawn").Pool(min(workers, len(tasks))) as pool:
            for r in pool.imap_unordered(_evaluate, tasks):
                keep(r)
    for label in configs:
        for name in seedless:
            run = cache.get(f"{label}/{name}/{first_seed}")
            if run is not None and run.get("config") == digests[label]:
                for seed in spec.heldout_seeds[1:]:
                    cache[f"{label}/{name}/{seed}"] = {**run, "key": f"{label}/{name}/{seed}", "seed": int(seed)}
    return {k: v for k, v in cache.items() if v.get("config") == digests[k.split("/")[0]]}


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([r["score"] if key == "score" else r["metrics"][key] for r in rows]))


def before_after(results: dict[str, dict], scenarios: Sequence[str], seeds: Sequence[int]) -> list[dict]:
    table = []
    for name in scenarios:
        row: dict[str, Any] = {"scenario": name}
        for label in ("default", "best"):
            rows = [results[f"{label}/{name}/{s}"] for s in seeds if f"{label}/{name}/{s}" in results]
            if not rows:
                continue
            row[label] = {"score": round(_mean(rows, "score"), 5), "falls": int(sum(r["metrics"]["fall"] for r in rows)),
                          **{m: round(_mean(rows, m), 4) for m in TABLE_METRICS}}
        if "default" in row and "best" in row and row["default"]["score"] > 0:
            row["change"] = round(row["best"]["score"] / row["default"]["score"] - 1.0, 4)
        table.append(row)
    return table


def goal_check(table: list[dict], target: str) -> dict:
    rows = {r["scenario"]: r for r in table}
    t = rows.get(target, {})
    improvement = -t["change"] if "change" in t else None
    falls = sum(r.get("best", {}).get("falls", 0) for r in table)
    worse = [(r["scenario"], r["change"]) for r in table if r["scenario"] != target and r.get("change", 0) > GOAL_WORSE]
    met = improvement is not None and improvement >= GOAL_IMPROVEMENT and falls == 0 and not worse
    return {"target": target, "improvement": improvement, "falls_with_best": falls,
            "worse_than_5pct": [{"scenario": s, "change": c} for s, c in worse], "met": bool(met)}


def _plots(study, out_dir: Path, multi: bool) -> dict[str, str | None]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna
    from optuna.trial import TrialState

    files: dict[str, str | None] = {}
    trials = study.get_trials(deepcopy=False)
    fig, ax = plt.subplots(figsize=(7, 4))
    if multi:
        done = [t for t in trials if t.state == TrialState.COMPLETE]
        front = {t.number for t in study.best_trials}
        ax.scatter([t.values[0] for t in done], [t.values[1] for t in done], c="0.6", label="trials")
        f = sorted([t for t in done if t.number in front], key=lambda t: t.values[0])
        ax.plot([t.values[0] for t in f], [t.values[1] for t in f], "o-", c="C3", label="Pareto front")
        ax.set_xlabel("tracking score (lower is better)")
        ax.set_ylabel("energy per metre (J/m)")
    else:
        comp = [(t.number, t.value) for t in trials if t.state == TrialState.COMPLETE]
        pruned = [(t.number, t.intermediate_values[max(t.intermediate_values)]) for t in trials
                  if t.state == TrialState.PRUNED and t.intermediate_values]
        if comp:
            ax.plot(*zip(*comp), "o", c="C0", label="complete")
            best, line = math.inf, []
            for n, v in sorted(comp):
                best = min(best, v)
                line.append((n, best))
            ax.step(*zip(*line), where="post", c="C3", label="best so far")
        if pruned:
            ax.plot(*zip(*pruned), "x", c="C1", label="pruned (fell)")
            ax.set_yscale("log")
        ax.set_xlabel("trial")
        ax.set_ylabel("mean score on the training seeds (lower is better)")
    ax.set_title("optimisation history")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "history.png", dpi=110)
    plt.close(fig)
    files["history"] = "history.png"
    files["importance"] = None
    try:
        imp = optuna.importance.get_param_importances(study, target=(lambda t: t.values[0]) if multi else None)
    except (RuntimeError, ValueError):  # fewer than two complete trials, or one parameter value only
        imp = {}
    if imp:
        fig, ax = plt.subplots(figsize=(7, 0.4 * len(imp) + 1.2))
        names = list(imp)[::-1]
        ax.barh(names, [imp[n] for n in names], color="C0")
        ax.set_xlabel("importance (fANOVA, share of the score's variance)")
        fig.tight_layout()
        fig.savefig(out_dir / "importance.png", dpi=110)
        plt.close(fig)
        files["importance"] = "importance.png"
    files["importances"] = {k: round(float(v), 4) for k, v in imp.items()}
    return files


def _trot_plot(out_dir: Path, scenario: str, seed: int) -> str | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {lab: out_dir / f"trot_{lab}.npz" for lab in ("default", "best")}
    if not all(p.exists() for p in runs.values()):
        return None
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for lab, p in runs.items():
        d = np.load(p)
        for i, ax in enumerate(axes):
            if lab == "default":
                ax.plot(d["t"], d["cmd"][:, i], "k--", lw=1, label="command")
            ax.plot(d["t"], d["vel"][:, i], lw=0.8, alpha=0.8, label=f"measured, {lab}", c="C0" if lab == "default" else "C3")
    for ax, lab in zip(axes, ("vx (m/s)", "vy (m/s)", "wz (rad/s)")):
        ax.set_ylabel(lab)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{scenario}, held-out seed {seed}: commanded vs measured (ground truth, body frame)",
                      fontsize=10)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(out_dir / "trot.png", dpi=110)
    plt.close(fig)
    return "trot.png"


def _slack_text(spec: StudySpec) -> str:
    return f" beyond {100 * spec.guard_slack:g} %" if spec.objective == "target_guarded" and spec.guard_slack else ""


_OBJECTIVE_TEXT = {
    "worst_relative": "; objective: the worst training scenario relative to the base configuration",
    "target_guarded": f"; objective: the first training scenario relative to the base configuration, plus "
                      f"{GUARD_PENALTY:g}x every other training scenario's excess over the base",
}


def write_report(root: str | Path, scenarios: Sequence[str], workers: int = 1,
                 log: Callable[[str], None] = lambda m: None) -> dict:
    root = Path(root)
    paths = StudyPaths(root)
    spec = StudySpec.model_validate(yaml.safe_load(paths.spec.read_text()))
    study = load_study(root)
    if not paths.best.exists() or not best_trials(study):
        raise TuneError(f"{root}: no complete trial yet, nothing to report (run more trials)")
    out_dir = root / "report"
    out_dir.mkdir(exist_ok=True)
    base, best = RunConfig.load(root), RunConfig.load(paths.best)
    from talk2escape.tuning.scenarios import load_scenarios

    sset = load_scenarios(spec.scenarios_file)
    profile_like = [n for n in [spec.scenarios[0], *scenarios] if sset.get(n).kind == "profile"]
    trot = profile_like[0] if profile_like else None
    results = heldout_results(root, spec, {"default": base, "best": best}, scenarios, trot, workers, log)
    table = before_after(results, scenarios, spec.heldout_seeds)
    goal = goal_check(table, spec.scenarios[0])
    files = _plots(study, out_dir, spec.multi_objective)
    files["trot"] = _trot_plot(out_dir, trot, spec.heldout_seeds[0]) if trot else None
    from talk2escape.tuning.search import study_summary

    summary = study_summary(study)
    md = _markdown(spec, summary, table, goal, files, best_trials(study))
    (out_dir / "report.md").write_text(md)
    report = {"markdown": str(out_dir / "report.md"), "table": table, "goal": goal, "study": summary,
              "importances": files.get("importances")}
    (out_dir / "report.json").write_text(json.dumps(report, indent=2))
    return report


def _fmt_change(c: float | None) -> str:
    return "" if c is None else f"{100 * c:+.1f} %"


def _markdown(spec: StudySpec, summary: dict, table: list[dict], goal: dict, files: dict, best: list) -> str:
    lines = ["# t2e tune report", "",
             f"Training scenarios: {', '.join(spec.scenarios)}; training seeds {spec.train_seeds}; held-out seeds "
             f"{spec.heldout_seeds}; sampler {spec.sampler}{', two objectives (tracking, energy per metre)' if spec.multi_objective else ''}{_OBJECTIVE_TEXT.get(spec.objective, '')}{_slack_text(spec)}.",
             f"Trials: {summary['trials']} ({summary['finished']} finished)"
             + (f", study wall time {summary['study_wall_s']:.0f} s." if "study_wall_s" in summary else "."), ""]
    if best:
        b = best[0]
        lines += [f"Best trial: #{b.number}, training score {b.user_attrs.get('score', float('nan')):.5f}", "",
                  "| parameter | value |", "| --- | --- |"]
        lines += [f"| `{k}` | {v:.5g} |" if isinstance(v, float) else f"| `{k}` | {v} |" for k, v in b.params.items()]
        lines.append("")
    if spec.multi_objective and best:
        lines += ["## Pareto front (tracking score vs energy per metre, training seeds)", "",
                  "| trial | tracking | energy (J/m) | score |", "| --- | --- | --- | --- |"]
        lines += [f"| {t.number} | {t.values[0]:.4f} | {t.values[1]:.1f} | {t.user_attrs.get('score', float('nan')):.4f} |"
                  for t in best]
        lines.append("")
    lines += ["## Held-out seeds: default vs best", "",
              "Mean over the held-out seeds; score lower is better; change = best / default - 1.", "",
              "| scenario | score default | score best | change | falls d/b | vx rmse d/b | wz rmse d/b | "
              "energy J/m d/b | slip m d/b |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in table:
        d, b = r.get("default", {}), r.get("best", {})
        if not d or not b:
            continue
        lines.append(f"| {r['scenario']} | {d['score']:.4f} | {b['score']:.4f} | {_fmt_change(r.get('change'))} | "
                     f"{d['falls']}/{b['falls']} | {d['vx_rmse']:.3f}/{b['vx_rmse']:.3f} | {d['wz_rmse']:.3f}/{b['wz_rmse']:.3f} | "
                     f"{d['energy_per_m']:.0f}/{b['energy_per_m']:.0f} | {d['slip_m']:.2f}/{b['slip_m']:.2f} |")
    imp = goal["improvement"]
    worse = ", ".join(f"{w['scenario']} {100 * w['change']:+.1f} %" for w in goal["worse_than_5pct"]) or "none"
    lines += ["", f"Goal (>= {GOAL_IMPROVEMENT:.0%} better on {goal['target']}, no fall, nothing else worse by more "
              f"than {GOAL_WORSE:.0%}): **{'met' if goal['met'] else 'not met'}** (improvement "
              f"{'n/a' if imp is None else f'{100 * imp:.1f} %'}, falls with best {goal['falls_with_best']}, "
              f"worse elsewhere: {worse}).",
              ""]
    for key, title in (("history", "Optimisation history"), ("importance", "Parameter importances"),
                       ("trot", "Trot: commanded vs measured velocity, default and best")):
        if files.get(key):
            lines += [f"## {title}", "", f"![{key}]({files[key]})", ""]
    if files.get("importances"):
        lines += ["| parameter | importance |", "| --- | --- |"]
        lines += [f"| `{k}` | {v:.3f} |" for k, v in files["importances"].items()]
        lines.append("")
    return "\n".join(lines)
