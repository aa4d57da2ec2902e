"""``t2e tune --backend mjx``: the same Optuna study, each generation of trials one batched MJX rollout.

The study folder, its SQLite storage, the samplers (CMA-ES or TPE), the resume rules and the
``best.yaml`` are those of :mod:`talk2escape.tuning.study`; what changes is how trials are scored. A
generation asks the sampler for ``population`` trials (``study.ask``), turns each into a parameter set
of the JAX controller, scores all of them in one rollout of ``population x len(train_seeds)`` robots
(:class:`~talk2escape.tuning.mjx_population.PopulationEvaluator`: the MJX training profile, seeded
command scales and two 30-60 N pushes per robot), and tells the sampler every score
(``study.tell``). A robot that falls scores ``FALL_PENALTY + 1``; the trial records how many of its
seeds fell. The rollout runs every robot to the end (a batch cannot stop one robot early), so the
penalty, not pruning, is what keeps the sampler away from falling regions.

The batched rollouts use ground-truth state (no Kalman filter); the study's held-out report
(``t2e tune report``, the ``--scenarios`` on the held-out seeds) re-scores default and best with the
CPU controller users run, estimator included.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import yaml

from talk2escape.config import RunConfig
from talk2escape.tuning.study import (_KEY, STUDY_NAME, ParamSpec, StudyPaths, StudySpec, TuneError, apply_params,
                                      finished_count, make_sampler, storage, suggest)


def check_mjx_space(space: dict[str, ParamSpec]) -> None:
    """Only ``locomotion.*`` fields that the JAX controller has can be searched on MJX (names the field)."""
    from talk2escape.control.jax_locomotion import TUNABLE_FIELDS

    for key in space:
        m = _KEY.match(key)
        if m is None or m.group(1) != "locomotion" or m.group(2) not in TUNABLE_FIELDS:
            raise TuneError(f"space: {key} is not a parameter of the JAX controller, so --backend mjx cannot search "
                            f"it (locomotion.{{{', '.join(TUNABLE_FIELDS)}}}; tracker.* needs --backend cpu)")


def candidate(base: RunConfig, params: dict[str, Any]) -> dict[str, Any]:
    """The JAX controller's parameter set for a trial: the touched fields' full values (tuples included)."""
    loco = apply_params(base, params).locomotion
    return {_KEY.match(k).group(2): getattr(loco, _KEY.match(k).group(2)) for k in params}


def optimize_mjx(root: Path, n_trials: int, on_generation: Callable[[Any], None] = lambda s: None,
                 log: Callable[[str], None] = lambda m: None) -> dict:
    """Generations of ``spec.population`` trials until the study has ``n_trials`` finished ones."""
    import jax
    import optuna

    from talk2escape.tuning.mjx_population import PopulationEvaluator

    paths = StudyPaths(Path(root))
    spec = StudySpec.model_validate(yaml.safe_load(paths.spec.read_text()))
    base = RunConfig.load(paths.root)
    space = spec.space()
    check_mjx_space(space)
    st = storage(paths)
    done = finished_count(optuna.load_study(study_name=STUDY_NAME, storage=st))
    study = optuna.load_study(study_name=STUDY_NAME, storage=st, sampler=make_sampler(spec, n_trials, 7919 * done))
    ev = PopulationEvaluator(base, {}, spec.population, list(spec.train_seeds))
    dev = jax.devices()[0]
    info = {"device": f"{dev.platform}:{getattr(dev, 'device_kind', str(dev))}", "robots_per_rollout": ev.batch,
            "generations": 0}
    while (left := n_trials - finished_count(study)) > 0:
        k = min(spec.population, left)
        trials = [study.ask() for _ in range(k)]
        params = [suggest(t, space) for t in trials]
        cands = [candidate(base, p) for p in params]
        cands += [cands[0]] * (spec.population - k)  # the compiled batch has a fixed size: pad, not told
        t0 = time.perf_counter()
        out = ev.evaluate(cands)
        wall = time.perf_counter() - t0
        for i, trial in enumerate(trials):
            score, falls = float(out["scores"][i]), int(out["falls"][i])
            trial.set_user_attr("backend", "mjx")
            trial.set_user_attr("score", score)
            trial.set_user_attr("mjx_falls", falls)
            trial.set_user_attr("generation", info["generations"])
            trial.set_user_attr("wall_s", round(wall / k, 3))
            if falls:
                trial.set_user_attr("fell_in", f"{falls} of {len(spec.train_seeds)} MJX seeds")
            study.tell(trial, score)
        info["generations"] += 1
        log(f"generation {info['generations']}: {k} trials in one rollout of {ev.batch} robots, {wall:.1f} s "
            f"(compile {ev.compile_s:.0f} s once), best {min(out['scores'][:k]):.4f}, "
            f"falls {int(out['falls'][:k].sum())}")
        on_generation(study)
    info["compile_s"] = round(ev.compile_s, 2)
    if ev.rollout_s:
        import numpy as np

        info["robot_s_per_wall_s"] = round(ev.batch * sum(d for _, d, _ in ev.profile) / float(np.median(ev.rollout_s)), 1)
    return info
