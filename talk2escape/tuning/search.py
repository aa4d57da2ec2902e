"""Running a study: a trial's scenarios and objective, the CPU workers (Optuna over the study's storage)
and the MJX backend (one batched rollout per generation), resumed after a kill; the best set written out."""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import socket
import sys
import time
import zlib
from pathlib import Path
from typing import Any, Callable, Sequence
import numpy as np
import yaml
from talk2escape.config import ConfigError, RunConfig
from talk2escape.tuning.study import (DB_FILE, STUDY_ATTR, STUDY_NAME, StudyPaths, StudySpec, TuneError, apply_params,
                                      check_storage_url, default_params, finished_count, make_sampler, show_url,
                                      storage, suggest)


# ---- one trial -----------------------------------------------------------------------------------
def evaluate_config(cfg: RunConfig, scenarios: Sequence[str], seeds: Sequence[int], scenario_set=None,
                    stop_on_fall: bool = True, on_result: Callable[[dict, list[dict]], None] | None = None) -> list[dict]:
    """Run every scenario under every seed (scenario-major); stop after the first fall if asked."""
    from talk2escape.tuning.scenarios import run_scenario, shipped_scenarios

    scenario_set = scenario_set or shipped_scenarios()
    results: list[dict] = []
    for name in scenarios:
        once = None  # a scenario the seed does not change runs once; its result stands for every seed
        for seed in seeds:
            if once is not None:
                r = {**once, "seed": int(seed)}
            else:
                r = run_scenario(cfg, name, seed, scenario_set)
                r.pop("trajectory")
                if not scenario_set.get(name).seeded:
                    once = r
            results.append(r)
            if on_result:
                on_result(r, results)
            if stop_on_fall and r["metrics"]["fall"]:
                return results
    return results


def scenario_means(results: list[dict]) -> dict[str, float]:
    names = list(dict.fromkeys(r["scenario"] for r in results))
    return {n: float(np.mean([r["score"] for r in results if r["scenario"] == n])) for n in names}


def relative_scores(results: list[dict], baseline: dict[str, float]) -> dict[str, float]:
    """Each scenario in ``results``: its mean score / the baseline's mean score (< 1: better)."""
    return {n: m / max(baseline[n], 1e-9) for n, m in scenario_means(results).items()}


def worst_relative(results: list[dict], baseline: dict[str, float]) -> float:
    """max over the scenarios in ``results`` of mean score / the baseline's mean score."""
    return max(relative_scores(results, baseline).values())


GUARD_PENALTY = 10.0  # target_guarded: 1 % worse on a guarded scenario costs as much as 10 % on the target


def target_guarded(results: list[dict], baseline: dict[str, float], target: str, slack: float = 0.0) -> float:
    """``target``'s mean score / the baseline's, plus GUARD_PENALTY x the excess ratio of every other scenario
    in ``results`` that is worse than the baseline by more than ``slack`` (a trial that stopped early is judged
    on what ran; the scenarios run target first)."""
    ratio = relative_scores(results, baseline)
    return ratio[target] + GUARD_PENALTY * sum(max(0.0, r - 1.0 - slack) for n, r in ratio.items() if n != target)


def objective_values(results: list[dict], multi: bool, baseline: dict[str, float] | None = None,
                     objective: str = "worst_relative", target: str | None = None,
                     guard_slack: float = 0.0) -> float | tuple[float, float]:
    if baseline is not None:
        if objective == "target_guarded":
            return target_guarded(results, baseline, target or results[0]["scenario"], guard_slack)
        return worst_relative(results, baseline)
    score = float(np.mean([r["score"] for r in results]))
    if not multi:
        return score
    return float(np.mean([r["tracking_score"] for r in results])), float(np.mean([r["metrics"]["energy_per_m"]
                                                                                   for r in results]))


class Objective:
    def __init__(self, spec: StudySpec, base: RunConfig, tags: dict[str, Any] | None = None):
        from talk2escape.tuning.scenarios import load_scenarios

        self.spec, self.base = spec, base
        self.tags = dict(tags or {})  # user attributes of every trial: the `t2e tune` run and study folder
        self.space = spec.space()
        self.scenario_set = load_scenarios(spec.scenarios_file)
        self._baseline: dict[str, float] | None = None

    def baseline(self) -> dict[str, float] | None:
        """The base configuration's mean score per training scenario (worst_relative only; computed once
        per worker: the simulation is deterministic, so every worker gets the same numbers)."""
        if self.spec.objective not in ("worst_relative", "target_guarded"):
            return None
        if self._baseline is None:
            self._baseline = scenario_means(evaluate_config(self.base, self.spec.scenarios, self.spec.train_seeds,
                                                            self.scenario_set, stop_on_fall=False))
        return self._baseline

    def __call__(self, trial):
        import optuna

        trial.set_user_attr("pid", os.getpid())
        for k, v in self.tags.items():  # first: a trial interrupted from here on is known to be this folder's
            trial.set_user_attr(k, v)
        params = suggest(trial, self.space)
        cfg = apply_params(self.base, params)  # a ConfigError fails the trial (optimize catches it)
        baseline = self.baseline()
        t0 = time.perf_counter()
        results = evaluate_config(cfg, self.spec.scenarios, self.spec.train_seeds, self.scenario_set)
        trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 2))
        trial.set_user_attr("results", [{k: r[k] for k in ("scenario", "seed", "score", "tracking_score")}
                                        | {"fall": r["metrics"]["fall"]} for r in results])
        trial.set_user_attr("score", float(np.mean([r["score"] for r in results])))
        fallen = [f"{r['scenario']} seed {r['seed']}" for r in results if r["metrics"]["fall"]]
        if fallen:
            trial.set_user_attr("fell_in", fallen[0])
            if not self.spec.multi_objective:  # the samplers learn from the value a pruned trial reported
                trial.report(self._value(results, baseline), len(results) - 1)
            raise optuna.TrialPruned(f"fell in {fallen[0]}")
        if baseline is not None:
            trial.set_user_attr("relative", {n: round(r, 5) for n, r in relative_scores(results, baseline).items()})
        return self._value(results, baseline)

    def _value(self, results: list[dict], baseline: dict[str, float] | None):
        return objective_values(results, self.spec.multi_objective, baseline, self.spec.objective,
                                self.spec.scenarios[0], self.spec.guard_slack)


def _optimize(root: str, n_trials: int, worker: int, callbacks: list | None = None,
              tags: dict[str, Any] | None = None) -> None:
    """One worker: trials until the study has ``n_trials`` finished ones."""
    import optuna
    from optuna.study import MaxTrialsCallback
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    paths = StudyPaths(Path(root))
    spec = StudySpec.model_validate(yaml.safe_load(paths.spec.read_text()))
    base = RunConfig.load(paths.root)
    st = storage(paths)
    probe = optuna.load_study(study_name=STUDY_NAME, storage=st)
    left = n_trials - finished_count(probe)
    if left <= 0:
        return
    offset = 7919 * finished_count(probe) + worker
    if paths.server and tags:  # other machines' runs start from the same count: their samplers must differ too
        offset += zlib.crc32(tags["run"].encode()) % 999_983
    study = optuna.load_study(study_name=STUDY_NAME, storage=st, sampler=make_sampler(spec, n_trials, offset))
    study.optimize(Objective(spec, base, tags), n_trials=left, catch=(ConfigError,),
                   callbacks=[MaxTrialsCallback(n_trials, states=(TrialState.COMPLETE, TrialState.PRUNED)),
                              *(callbacks or [])])


def _worker_main(root: str, n_trials: int, worker: int, parent_pid: int, tags: dict[str, Any]) -> None:
    from talk2escape.campaign.folder import watch_parent

    watch_parent(parent_pid)  # a killed `t2e tune` takes its workers with it (its trials are requeued on resume)
    _optimize(root, n_trials, worker, tags=tags)


def folder_tag(root: Path) -> str:
    """This study folder on this machine (a server study's trials say which folder ran them)."""
    return f"{socket.gethostname()}:{Path(root).resolve()}"


# ---- the study -----------------------------------------------------------------------------------
def prepare_study(root: Path, spec: StudySpec, base: RunConfig, storage_url: str | None = None):
    """Create the study folder or check that it holds the same study; requeue trials a kill interrupted.
    ``storage_url``: the PostgreSQL database of the trials (recorded in the folder; None: the one the folder
    recorded, else its SQLite file). Returns the study, the requeued count and the server's URL (or None)."""
    import optuna
    from optuna.study import StudyDirection
    from optuna.trial import TrialState

    paths = StudyPaths(root)
    recorded = paths.server
    if storage_url is not None:
        storage_url = check_storage_url(storage_url)
        if paths.db.exists():
            raise TuneError(f"{root}: its trials live in its {DB_FILE} (SQLite): drop --storage, or use a new "
                            "--study folder")
        if recorded is not None and show_url(recorded) != show_url(storage_url):
            raise TuneError(f"{root}: its trials live in {show_url(recorded)}, not {show_url(storage_url)}: give "
                            "the same --storage, or use a new --study folder")
    url = storage_url or recorded  # None: the folder's SQLite file
    if paths.spec.exists():
        old = StudySpec.model_validate(yaml.safe_load(paths.spec.read_text()))
        diff = [k for k in StudySpec.model_fields if getattr(old, k) != getattr(spec, k)]
        if diff:
            raise TuneError(f"{root}: holds another study (different {', '.join(diff)}); use a new --study folder")
        if RunConfig.load(root).model_dump() != base.model_dump():
            raise TuneError(f"{root}: holds a study with another base configuration (--config/--set); "
                            "use a new --study folder")
    root.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st = storage(paths, url)  # a server that cannot be reached stops here, before the folder is written
    if storage_url is not None and recorded != storage_url:
        paths.storage_file.write_text(storage_url + "\n")
        paths.storage_file.chmod(0o600)  # the URL may hold a password (better: ~/.pgpass or PGPASSWORD)
    if not paths.spec.exists():
        paths.spec.write_text(yaml.safe_dump(spec.model_dump(), sort_keys=False))
        base.save(root)
    try:
        st.create_new_study([StudyDirection.MINIMIZE] * (2 if spec.multi_objective else 1), STUDY_NAME)
        created = True
    except optuna.exceptions.DuplicatedStudyError:
        created = False
    study = optuna.load_study(study_name=STUDY_NAME, storage=st)
    where = f"the study {STUDY_NAME!r} in {show_url(url)}" if url else str(root)
    attrs = st.get_study_system_attrs(study._study_id)
    deadline = time.time() + 60
    while url and not created and STUDY_ATTR not in attrs and time.time() < deadline:
        time.sleep(0.5)  # another machine created the study a moment ago: it records it after the baseline
        attrs = st.get_study_system_attrs(study._study_id)
    if STUDY_ATTR not in attrs:
        if not study.trials:
            defaults = default_params(base, spec.space())
            if defaults is not None:  # the base controller is trial 0: the search starts from a known point
                study.enqueue_trial(defaults, user_attrs={"baseline": True})
            for k, point in enumerate(spec.start_points):
                study.enqueue_trial(point, user_attrs={"start_point": k})
        # what the study searches, from what: a machine with other settings is refused (the folder's
        # tune.yaml guards a SQLite study; a server's study is shared by folders on many machines)
        st.set_study_system_attr(study._study_id, STUDY_ATTR, {"spec": spec.model_dump(mode="json"),
                                                               "config": base.model_dump(mode="json")})
    elif url:
        old = StudySpec.model_validate(attrs[STUDY_ATTR]["spec"])
        diff = [k for k in StudySpec.model_fields if getattr(old, k) != getattr(spec, k)]
        if diff:
            raise TuneError(f"{where}: holds another study (different {', '.join(diff)}); give the same settings, "
                            "or use another database (createdb) for a new study")
        if RunConfig.model_validate(attrs[STUDY_ATTR]["config"]).model_dump() != base.model_dump():
            raise TuneError(f"{where}: holds a study with another base configuration (--config/--set); give the "
                            "same, or use another database (createdb) for a new study")
    requeued = 0
    tag = folder_tag(root)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        # only this process may run this folder's trials (folder lock), so a running trial of this folder
        # belongs to a dead process; a server's trial of another folder may be running on another machine
        # (its heartbeat tells: storage() requeues it once silent)
        if url and t.user_attrs.get("folder") != tag:
            continue
        try:  # the reason first: a finished trial cannot be written to any more
            st.set_trial_system_attr(t._trial_id, "fail_reason", "interrupted (process killed); parameters requeued")
            st.set_trial_state_values(t._trial_id, TrialState.FAIL)
        except optuna.exceptions.UpdateFinishedTrialError:
            continue  # another machine found it silent first and requeued it
        if set(t.params) == set(spec.space()):
            study.enqueue_trial(t.params, user_attrs={"requeued_from": t.number})
            requeued += 1
    return study, requeued, url


class _Bar:
    """A tqdm bar of finished trials with the best score; without it (logs), one line per finished trial."""

    def __init__(self, total: int, done: int, enabled: bool, log: Callable[[str], None] = lambda m: None):
        self.bar = None
        self.log, self.seen = log, None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="trial", desc="t2e tune", file=sys.stderr,
                            dynamic_ncols=True)

    def update(self, study) -> None:
        if self.bar is None:
            self._log_new(study)
            return
        self.bar.n = min(self.bar.total, finished_count(study))
        best = best_trials(study)
        if best:
            self.bar.set_postfix_str(f"best {best[0].user_attrs.get('score', float('nan')):.4f} (#{best[0].number})")
        self.bar.refresh()

    def _log_new(self, study) -> None:
        from optuna.trial import TrialState

        ended = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))]
        if self.seen is None:  # the trials of earlier runs are not news
            self.seen = {t.number for t in ended}
            return
        for t in sorted(ended, key=lambda t: t.number):
            if t.number not in self.seen:
                self.seen.add(t.number)
                what = f"pruned ({t.user_attrs.get('fell_in', 'fell')})" if t.state == TrialState.PRUNED else \
                    f"score {t.user_attrs.get('score', float('nan')):.4f}"
                self.log(f"trial {t.number}: {what}, {t.user_attrs.get('wall_s', 0):.0f} s")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_study(root: Path, spec: StudySpec, base: RunConfig, n_trials: int, workers: int = 1,
              progress: bool = True, log: Callable[[str], None] = lambda m: None,
              storage_url: str | None = None) -> dict:
    """Run (or resume) the study to ``n_trials`` finished trials; write ``best.yaml``. ``storage_url``: a
    PostgreSQL database holding the trials (``t2e tune --storage``; the folder remembers it)."""
    from talk2escape.campaign.folder import CampaignError, FolderLock

    if spec.multi_objective and spec.sampler == "cmaes":
        raise TuneError("--sampler cmaes has one objective only: use tpe (or random) with --multi-objective")
    if spec.backend == "mjx":
        from talk2escape.tuning.mjx_backend import check_mjx_space

        check_mjx_space(spec.space())
        if spec.multi_objective:
            raise TuneError("--backend mjx scores tracking only: drop --multi-objective (or use --backend cpu)")
        if workers > 1:
            raise TuneError("--backend mjx: one process drives the GPU (its batch is the parallelism): use --workers 1")
    root = Path(root)
    try:
        lock = FolderLock(root, command="t2e tune").__enter__()
    except CampaignError as exc:
        raise TuneError(str(exc)) from None
    try:
        study, requeued, url = prepare_study(root, spec, base, storage_url)
        done = finished_count(study)
        if requeued:
            log(f"{requeued} interrupted trial(s) requeued")
        log(f"study {root}{f' (trials in {show_url(url)})' if url else ''}: {done} finished trial(s), "
            f"{max(0, n_trials - done)} to go, {workers} worker(s)")
        # the trials this run finishes (a server's study may also be run from other machines meanwhile)
        tags = {"run": f"{socket.gethostname()}:{os.getpid()}:{time.time():.3f}", "folder": folder_tag(root)}
        bar = _Bar(n_trials, done, progress, log)
        bar.update(study)
        t0 = time.perf_counter()
        mjx_info = None
        if done < n_trials and spec.backend == "mjx":
            from talk2escape.tuning.mjx_backend import optimize_mjx

            mjx_info = optimize_mjx(root, n_trials, on_generation=bar.update, log=log)
        elif done < n_trials:
            if workers <= 1:
                _optimize(str(root), n_trials, 0, callbacks=[lambda s, t: bar.update(s)], tags=tags)
            else:
                ctx = mp.get_context("spawn")
                procs = [ctx.Process(target=_worker_main, args=(str(root), n_trials, w, os.getpid(), tags),
                                     daemon=False)
                         for w in range(workers)]
                for p in procs:
                    p.start()
                while any(p.is_alive() for p in procs):
                    bar.update(study)
                    time.sleep(1.0)
                bad = [p.exitcode for p in procs if p.exitcode]
                if bad:
                    log(f"worker(s) exited with {bad}")
        wall = time.perf_counter() - t0
        bar.update(study)
        bar.close()
        summary = study_summary(study)
        if spec.backend == "mjx":
            mine = finished_count(study) - done
        else:
            from optuna.trial import TrialState

            mine = sum(t.user_attrs.get("run") == tags["run"]
                       for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))
        summary["this_run"] = {"wall_s": round(wall, 1), "trials_finished": mine, "workers": workers,
                               "trials_per_hour": round(3600 * mine / wall, 1) if wall > 0 and mine else None}
        if mjx_info is not None:
            summary["mjx"] = mjx_info
        write_best(root, study, base, spec)
        return summary
    finally:
        lock.__exit__(None, None, None)


def best_trials(study) -> list:
    """The best trial (single objective) or the Pareto front sorted by the combined score."""
    from optuna.trial import TrialState

    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not complete:
        return []
    if len(study.directions) == 1:
        return [min(complete, key=lambda t: t.value)]
    return sorted(study.best_trials, key=lambda t: t.user_attrs.get("score", math.inf))


def write_best(root: Path, study, base: RunConfig, spec: StudySpec) -> Path | None:
    import json

    best = best_trials(study)
    if not best:
        return None
    cfg = apply_params(base, best[0].params)
    path = StudyPaths(root).best
    header = (f"# t2e tune: the base configuration with trial {best[0].number}'s parameters "
              f"(score {best[0].user_attrs.get('score', float('nan')):.5f} on {', '.join(spec.scenarios)}, "
              f"training seeds {spec.train_seeds})\n# " +
              "\n# ".join(f"{k}: {v}" for k, v in best[0].params.items()) + "\n")
    path.write_text(header + yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    if spec.multi_objective:
        front = [{"trial": t.number, "tracking": t.values[0], "energy_per_m": t.values[1],
                  "score": t.user_attrs.get("score"), "params": t.params} for t in best]
        (root / "pareto.json").write_text(json.dumps(front, indent=2))
    return path


def study_summary(study) -> dict:
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    count = {s.name.lower(): sum(t.state == s for t in trials) for s in TrialState}
    best = best_trials(study)
    started = [t.datetime_start for t in trials if t.datetime_start]
    ended = [t.datetime_complete for t in trials if t.datetime_complete]
    out: dict[str, Any] = {"trials": {k: v for k, v in count.items() if v}, "finished": finished_count(study)}
    if started and ended:
        out["study_wall_s"] = round((max(ended) - min(started)).total_seconds(), 1)
    if best:
        out["best"] = {"trial": best[0].number, "score": best[0].user_attrs.get("score"),
                       "values": list(best[0].values), "params": best[0].params}
        if len(study.directions) > 1:
            out["pareto_front"] = [{"trial": t.number, "values": list(t.values)} for t in best]
    return out


def parse_seeds(text: str, what: str) -> list[int]:
    """``0,1,2`` or ``0-4`` (inclusive)."""
    try:
        out: list[int] = []
        for part in str(text).split(","):
            part = part.strip()
            if "-" in part[1:]:
                a, b = part.split("-", 1)
                out += list(range(int(a), int(b) + 1))
            elif part:
                out.append(int(part))
    except ValueError:
        raise TuneError(f"{what} {text!r}: expected integers like 0,1,2 or 0-4") from None
    if not out:
        raise TuneError(f"{what}: at least one seed")
    return out
