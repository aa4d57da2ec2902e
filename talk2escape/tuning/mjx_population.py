"""Population evaluation on MJX: many controller parameter sets x many disturbance seeds, one rollout.

The GPU half of controller tuning, behind ``t2e tune --backend mjx``: a sampler proposes a
generation of parameter sets (dicts of ``locomotion.*`` fields), :meth:`PopulationEvaluator.evaluate`
scores all of them at once, the sampler is told the scores. :func:`cmaes_search` is that loop with the
``cmaes`` package's CMA-ES (the one Optuna's ``CmaEsSampler`` wraps).

One generation is ONE batched rollout of ``population x seeds`` robots: robot ``(i, s)`` runs
parameter set ``i`` under disturbance seed ``s``. A seed fixes the command scale (0.6..1.0 of the
profile) and the pushes (``pushes_per_robot`` lateral pushes of 30-60 N for 0.2 s at random times,
random direction), the tuning scenarios' push range. The score of a robot is
``vx_rmse + vy_rmse + 0.5 wz_rmse`` (ground truth, body frame, after settling), or
``FALL_PENALTY + 1`` if it fell (or its simulation diverged);
a parameter set's score is its mean over the seeds (lower is better).

The state is the simulator's ground truth; the batched controller has no Kalman filter (see
:mod:`talk2escape.control.jax_locomotion`). Best parameters should be re-scored by the CPU
controller (what users run): :func:`cpu_rescore` does that on the ``t2e bench locomotion --push``
scenario, which no training seed contains.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from talk2escape.config import LocomotionConfig, RunConfig

FALL_PENALTY = 10.0
PUSH_RANGE_N = (30.0, 60.0)
PUSH_DURATION_S = 0.2
TICK = 0.002

# An example search space: field -> (low, high, log scale). Scalar locomotion fields only.
EXAMPLE_SPACE: dict[str, tuple[float, float, bool]] = {
    "raibert_k": (0.05, 0.35, False),
    "step_height": (0.05, 0.12, False),
    "disturbance_tau": (0.1, 2.0, True),
    "terminal_weight": (1.0, 10.0, True),
    "late_contact_phase": (0.1, 0.5, False),
    "touchdown_speed": (0.1, 0.6, False),
}

TRAIN_PROFILE = (
    ("stand", 0.5, (0.0, 0.0, 0.0)),
    ("forward", 2.0, (0.5, 0.0, 0.0)),
    ("turn", 1.5, (0.0, 0.0, 1.0)),
    ("lateral", 1.5, (0.0, 0.3, 0.0)),
    ("backward", 1.5, (-0.3, 0.0, 0.0)),
)


def check_space(space: dict, base: LocomotionConfig) -> None:
    """Refuse unknown or non-scalar fields and empty ranges, naming the field."""
    from talk2escape.control.jax_locomotion import TUNABLE_FIELDS

    for name, spec in space.items():
        if name not in TUNABLE_FIELDS:
            raise ValueError(f"space: locomotion.{name} is not tunable on the mjx backend "
                             f"(tunable: {', '.join(TUNABLE_FIELDS)})")
        if np.ndim(getattr(base, name)) != 0 or name == "mpc_every_ticks":
            raise ValueError(f"space: locomotion.{name}: only scalar float fields can be searched here")
        lo, hi, log = spec
        if not lo < hi or (log and lo <= 0.0):
            raise ValueError(f"space: locomotion.{name}: bad range [{lo}, {hi}]{' (log)' if log else ''}")


def make_pushes(seed: int, ticks: int, per_robot: int, rng_offset: int = 0) -> np.ndarray:
    """(per_robot, 5) pushes of one disturbance seed: [first tick, last tick, fx, fy, fz]."""
    rng = np.random.default_rng(10_000 + seed + rng_offset)
    n_push = int(round(PUSH_DURATION_S / TICK))
    out = np.zeros((per_robot, 5))
    if per_robot == 0:
        return out
    slots = np.linspace(int(0.2 * ticks), int(0.9 * ticks), per_robot + 1).astype(int)
    for j in range(per_robot):
        start = rng.integers(slots[j], max(slots[j] + 1, slots[j + 1] - n_push))
        mag = rng.uniform(*PUSH_RANGE_N)
        ang = rng.uniform(-math.pi, math.pi)
        out[j] = (start, start + n_push - 1, mag * math.cos(ang), mag * math.sin(ang), 0.0)
    return out


@dataclass
class PopulationEvaluator:
    """Scores ``population`` parameter sets over ``seeds`` disturbance seeds in one batched rollout."""

    cfg: RunConfig
    space: dict
    population: int
    seeds: list[int]
    profile: tuple = TRAIN_PROFILE
    pushes_per_robot: int = 2
    _ro: object = field(default=None, init=False, repr=False)
    compile_s: float = field(default=0.0, init=False)
    rollout_s: list[float] = field(default_factory=list, init=False)

    def __post_init__(self):
        check_space(self.space, self.cfg.locomotion)
        if self.population < 1 or not self.seeds:
            raise ValueError("population and seeds: at least one each")

    @property
    def batch(self) -> int:
        return self.population * len(self.seeds)

    def _inputs(self):
        import jax.numpy as jnp

        from talk2escape.tuning.mjx_rollout import command_schedule

        ticks = int(round(sum(d for _, d, _ in self.profile) / TICK))
        cmds, use = command_schedule(self.profile, ticks)
        scale = np.array([np.random.default_rng(20_000 + s).uniform(0.6, 1.0) for s in self.seeds])
        pushes = np.stack([make_pushes(s, ticks, self.pushes_per_robot) for s in self.seeds])  # (S, K, 5)
        # robot index = i * S + s
        scale_b = np.tile(scale, self.population)
        pushes_b = np.tile(pushes, (self.population, 1, 1))
        return (ticks, jnp.asarray(cmds, jnp.float32), jnp.asarray(scale_b, jnp.float32), jnp.asarray(use),
                jnp.asarray(pushes_b, jnp.float32) if self.pushes_per_robot else None)

    def params_batch(self, candidates: list[dict]):
        """LocoParams with a leading batch axis: candidate i repeated over the seeds."""
        import jax.numpy as jnp

        from talk2escape.control.jax_locomotion import params_from_config

        if len(candidates) != self.population:
            raise ValueError(f"expected {self.population} parameter sets, got {len(candidates)}")
        base = params_from_config(self.cfg.locomotion)
        S = len(self.seeds)
        cols = {}
        for name in base._fields:
            v = np.asarray(getattr(base, name))
            per = np.stack([np.asarray(c.get(name, v), v.dtype) for c in candidates])  # (P, ...)
            cols[name] = jnp.asarray(np.repeat(per, S, axis=0))
        return type(base)(**cols)

    def evaluate(self, candidates: list[dict]) -> dict:
        """Scores (population,) and per-candidate details for one generation."""
        import jax

        from talk2escape.tuning.mjx_rollout import compile_rollout, make_rollout

        ticks, cmds, scale, use, pushes = self._inputs()
        params = self.params_batch(candidates)
        if self._ro is None:
            self._ro = make_rollout(self.cfg, self.batch, ticks, record=1)
            self.compile_s = compile_rollout(self._ro, params, cmds, scale, use, pushes)
        t0 = time.perf_counter()
        res = self._ro(params, cmds, scale, use, pushes)
        jax.block_until_ready(res)
        self.rollout_s.append(time.perf_counter() - t0)
        rmse = np.sqrt(np.asarray(res.sq_err) / np.maximum(np.asarray(res.n_err), 1)[:, None])  # (B, 3)
        fell = np.asarray(res.fell) | ~np.all(np.isfinite(rmse), axis=1)
        # a fallen robot's tracking error after its fall says nothing: it scores the penalty plus 1
        robot_score = np.where(fell, FALL_PENALTY + 1.0, rmse[:, 0] + rmse[:, 1] + 0.5 * rmse[:, 2])
        S = len(self.seeds)
        scores = robot_score.reshape(self.population, S).mean(axis=1)
        return {"scores": scores, "falls": fell.reshape(self.population, S).sum(axis=1),
                "rmse": np.where(fell[:, None], np.nan, rmse).reshape(self.population, S, 3),
                "robot_seconds": self.batch * ticks * TICK}


def _to_unit(space: dict, params: dict) -> np.ndarray:
    out = []
    for name, (lo, hi, log) in space.items():
        v = params[name]
        out.append((math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if log else (v - lo) / (hi - lo))
    return np.clip(np.array(out), 0.0, 1.0)


def _from_unit(space: dict, x: np.ndarray) -> dict:
    out = {}
    for (name, (lo, hi, log)), u in zip(space.items(), np.clip(x, 0.0, 1.0)):
        out[name] = float(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))) if log else lo + u * (hi - lo))
    return out


def cmaes_search(evaluator: PopulationEvaluator, generations: int, seed: int = 0) -> dict:
    """CMA-ES (``cmaes`` package) in the unit cube of the space, starting from the configured defaults.

    Generation 0 also scores the default parameter set (as candidate 0), so the report compares like
    with like: same seeds, same rollout.
    """
    from cmaes import CMA

    space = evaluator.space
    default = {name: float(getattr(evaluator.cfg.locomotion, name)) for name in space}
    x0 = _to_unit(space, default)
    opt = CMA(mean=x0, sigma=0.25, bounds=np.tile([0.0, 1.0], (len(space), 1)), seed=seed,
              population_size=evaluator.population)
    history, best, best_score, default_score = [], None, math.inf, None
    for gen in range(generations):
        xs = [opt.ask() for _ in range(opt.population_size)]
        if gen == 0:
            xs[0] = x0.copy()
        cands = [_from_unit(space, x) for x in xs]
        ev = evaluator.evaluate(cands)
        scores = ev["scores"]
        if gen == 0:
            default_score = float(scores[0])
        opt.tell([(x, float(s)) for x, s in zip(xs, scores)])
        i = int(np.argmin(scores))
        if scores[i] < best_score:
            best_score, best = float(scores[i]), cands[i]
        history.append({"generation": gen, "best": round(float(scores[i]), 5), "mean": round(float(np.mean(scores)), 5),
                        "falls": int(ev["falls"].sum()), "rollout_s": round(evaluator.rollout_s[-1], 3)})
    return {"default": default, "default_score": default_score, "best": best, "best_score": best_score,
            "history": history}


def cpu_rescore(cfg: RunConfig, params: dict) -> dict:
    """The CPU controller (ground-truth estimator) on ``t2e bench locomotion --push`` with ``params``."""
    from talk2escape.tuning.testbed import run_locomotion_bench

    c = cfg.model_copy(deep=True)
    for k, v in params.items():
        setattr(c.locomotion, k, v)
    r = run_locomotion_bench(c, push=True, estimator="ground_truth")
    score = FALL_PENALTY + 1.0 if r["falls"] else r["vx_rmse"] + r["vy_rmse"] + 0.5 * r["wz_rmse"]
    return {"score": round(score, 5), "vx_rmse": r["vx_rmse"], "vy_rmse": r["vy_rmse"], "wz_rmse": r["wz_rmse"],
            "falls": r["falls"], "real_time_factor": r["real_time_factor"]}


def run_population_search(cfg: RunConfig, population: int, seeds: int, generations: int,
                          space: dict | None = None, cpu: bool = True, seed: int = 0) -> dict:
    """CMA-ES on MJX over training seeds, then default vs best re-scored on the CPU (held-out scenario)."""
    import jax

    space = dict(space or EXAMPLE_SPACE)
    ev = PopulationEvaluator(cfg, space, population, list(range(seeds)))
    t0 = time.perf_counter()
    out = cmaes_search(ev, generations, seed)
    wall = time.perf_counter() - t0
    dev = jax.devices()[0]
    result = {
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', str(dev))}",
        "population": population, "seeds": seeds, "generations": generations, "robots_per_rollout": ev.batch,
        "space": {k: list(v) for k, v in space.items()},
        "compile_s": round(ev.compile_s, 2), "search_wall_s": round(wall, 2),
        "robot_s_per_wall_s": round(ev.batch * sum(d for _, d, _ in ev.profile) / float(np.median(ev.rollout_s)), 1),
        "mjx_default_score": round(out["default_score"], 5), "mjx_best_score": round(out["best_score"], 5),
        "best": {k: round(v, 5) for k, v in out["best"].items()}, "default": out["default"],
        "history": out["history"],
        "state": "ground truth in the batched rollouts",
    }
    if cpu:
        result["cpu_heldout"] = {"scenario": "t2e bench locomotion --push (ground-truth estimator)",
                                 "default": cpu_rescore(cfg, {}), "best": cpu_rescore(cfg, out["best"])}
    return result
