"""``t2e tune``: a resumable Optuna search over controller parameters against scored scenarios.

A study is one folder::

    DIR/tune.yaml     what is searched: the space, scenarios, seeds, sampler, objectives (a re-run must match)
    DIR/config.yaml   the base run configuration every trial starts from
    DIR/study.db      Optuna's RDB storage (SQLite): every trial, its parameters, scores and state
    DIR/storage.url   instead of study.db with ``--storage URL``: the PostgreSQL database holding the trials
    DIR/best.yaml     the base configuration with the best trial's parameters (``--config best.yaml``)
    DIR/pareto.json   the Pareto front (two-objective mode)
    DIR/report/       report.md, history.png, importance.png, trot.png, heldout.json (tuning/report.py)

A trial sets every parameter of the space (``locomotion.*`` / ``tracker.*`` fields, ``[i]`` for an
element of a tuple field), runs each training scenario under each training seed, and scores the mean of
the scenario scores (lower is better); in the two-objective mode the objectives are the tracking part
of the score and the energy per metre, and the report gives the Pareto front. A fall in any scenario
ends the trial at once as *pruned* (the robot on the floor is all there is to know); the samplers are
told the mean score so far, fall penalty included.

Resuming and workers: the study lives in SQLite, so the same command after a kill goes on where it
stopped. Finished trials (complete or pruned) are kept and never evaluated again; a trial that was
running when its process died is marked failed and its parameters are queued again, so the sampler's
proposal is not lost. ``--workers K`` starts K processes that share the study: each asks the storage
for a new trial (Optuna hands every trial to exactly one of them) until the study has ``--trials``
finished trials (K-1 more may finish when several end at once). A folder lock keeps a second
``t2e tune`` off a study that is running.

A PostgreSQL server (``--storage postgresql+psycopg2://user@host:port/db``, Optuna's way for workers on
many machines) holds the trials instead: each machine runs ``t2e tune`` with its own study folder (its
config, reports and best.yaml) and the same URL, and they share the study as local workers do. The
study records its specification and base configuration in the database, so a machine with other
settings is refused. A running trial there may belong to another machine: on resume only this folder's
own interrupted trials are requeued at once; the others carry a heartbeat (every HEARTBEAT_S seconds)
and are failed and requeued by whichever worker sees them silent for GRACE_S seconds.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field

from talk2escape.config import ConfigError, RunConfig

EXAMPLE_SPACE_FILE = Path(__file__).resolve().parents[1] / "assets" / "tune" / "example_space.yaml"
STUDY_NAME = "tune"
SPEC_FILE, DB_FILE, BEST_FILE, STORAGE_FILE = "tune.yaml", "study.db", "best.yaml", "storage.url"
HEARTBEAT_S, GRACE_S = 60, 300  # a server study: a running trial's heartbeat; silent this long, it is requeued
STUDY_ATTR = "t2e_tune"  # the study's system attribute: its specification and base configuration
_TABLES_LOCK = 0x7432655F  # the PostgreSQL advisory lock key under which Optuna's tables are created
_KEY = re.compile(r"^(locomotion|tracker)\.([a-z_0-9]+)(?:\[(\d+)\])?$")


class TuneError(ValueError):
    """A study cannot start (bad space, another study in the folder); the message says what to fix."""


# ---- the search space ----------------------------------------------------------------------------
class ParamSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    low: float | None = None
    high: float | None = None
    log: bool = False
    int_: bool = Field(False, alias="int")
    choices: list[Any] | None = None


def parse_space(data: Any, source: str = "space") -> dict[str, ParamSpec]:
    """Validate a search space (``{"params": {key: spec}}``) against the run configuration."""
    if not isinstance(data, dict) or not isinstance(data.get("params"), dict) or not data["params"]:
        raise TuneError(f"{source}: expected a mapping `params:` of field -> {{low, high[, log, int]}} or {{choices}}")
    out: dict[str, ParamSpec] = {}
    base = RunConfig()
    for key, raw in data["params"].items():
        where = f"{source}: {key}"
        m = _KEY.match(str(key))
        if not m:
            raise TuneError(f"{where}: only locomotion.FIELD / tracker.FIELD (FIELD[i] for a tuple element) can be searched")
        section, name, index = m.group(1), m.group(2), m.group(3)
        sec = getattr(base, section)
        if name not in type(sec).model_fields:
            raise TuneError(f"{where}: {section} has no field {name!r}")
        value = getattr(sec, name)
        if index is not None and (not isinstance(value, tuple) or int(index) >= len(value)):
            raise TuneError(f"{where}: {section}.{name} is not a tuple with an element {index}")
        if index is None and isinstance(value, tuple):
            raise TuneError(f"{where}: {section}.{name} is a tuple: search its elements ({key}[0], ...)")
        try:
            spec = ParamSpec.model_validate(raw if isinstance(raw, dict) else {})
        except Exception as exc:  # pydantic's message names the bad key
            raise TuneError(f"{where}: {exc}") from None
        if spec.choices is not None:
            if not spec.choices or spec.low is not None or spec.high is not None:
                raise TuneError(f"{where}: either a non-empty `choices` list or `low`/`high`, not both")
            samples = spec.choices
        else:
            if spec.low is None or spec.high is None or not spec.low < spec.high:
                raise TuneError(f"{where}: needs low < high (got {spec.low}, {spec.high})")
            if spec.log and spec.low <= 0.0:
                raise TuneError(f"{where}: a log range needs low > 0")
            samples = [spec.low, spec.high]
        for v in samples:  # every end of the range must be a valid configuration value
            try:
                apply_params(base, {key: v})
            except ConfigError as exc:
                raise TuneError(f"{where}: value {v!r} is not valid here:\n{exc}") from None
        out[str(key)] = spec
    return out


def load_space(path: str | Path) -> tuple[dict[str, ParamSpec], str]:
    """The space of a YAML file and its text (kept in the study, so ``<(t2e tune example-space)`` works)."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise TuneError(f"{path}: cannot read the space file: {exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise TuneError(f"{path}: not valid YAML: {exc}") from None
    return parse_space(data, str(path)), text


def apply_params(cfg: RunConfig, params: dict[str, Any]) -> RunConfig:
    """``cfg`` with the parameters set (``locomotion.q_weights[5]`` sets one element of the tuple)."""
    overrides: dict[str, Any] = {}
    tuples: dict[str, list] = {}
    for key, value in params.items():
        m = _KEY.match(key)
        if m is None:
            raise ConfigError(f"parameter {key!r}: not a locomotion.* / tracker.* field")
        field = f"{m.group(1)}.{m.group(2)}"
        if m.group(3) is None:
            overrides[field] = value
        else:
            cur = tuples.setdefault(field, list(getattr(getattr(cfg, m.group(1)), m.group(2))))
            cur[int(m.group(3))] = value
    overrides.update(tuples)
    return cfg.with_overrides(overrides)


def default_params(cfg: RunConfig, space: dict[str, ParamSpec]) -> dict[str, Any] | None:
    """The base configuration's values of the space's parameters, or None if one lies outside the space."""
    out = {}
    for key in space:
        m = _KEY.match(key)
        v = getattr(getattr(cfg, m.group(1)), m.group(2))
        v = v[int(m.group(3))] if m.group(3) is not None else v
        s = space[key]
        if s.choices is not None:
            if v not in s.choices:
                return None
        elif not s.low <= v <= s.high:
            return None
        out[key] = int(v) if s.int_ else v
    return out


def start_point(cfg: RunConfig, space: dict[str, ParamSpec], source: str) -> dict[str, Any]:
    """A configuration's values of the space's parameters (``--start-from``); refused, naming the parameter,
    when one lies outside the space."""
    point = default_params(cfg, space)
    if point is None:
        for key in space:
            one = default_params(cfg, {key: space[key]})
            if one is None:
                raise TuneError(f"--start-from {source}: its {key} lies outside the search space")
    return point


def suggest(trial, space: dict[str, ParamSpec]) -> dict[str, Any]:
    out = {}
    for key, s in space.items():
        if s.choices is not None:
            out[key] = trial.suggest_categorical(key, s.choices)
        elif s.int_:
            out[key] = trial.suggest_int(key, int(s.low), int(s.high), log=s.log)
        else:
            out[key] = trial.suggest_float(key, s.low, s.high, log=s.log)
    return out


# ---- the study's specification -------------------------------------------------------------------
class StudySpec(BaseModel):
    """What a study searches; a resumed study must be given the same (the trial count may grow)."""

    model_config = ConfigDict(extra="forbid")
    space_yaml: str
    scenarios: list[str]
    train_seeds: list[int]
    heldout_seeds: list[int]
    sampler: str = "tpe"
    multi_objective: bool = False
    seed: int = 0
    scenarios_file: str | None = None
    backend: Literal["cpu", "mjx"] = "cpu"  # mjx: each generation of trials one batched MJX rollout (tune_mjx.py)
    population: int = Field(16, ge=1)  # trials per MJX rollout (--backend mjx)
    # --start-from: points enqueued after the baseline (a configuration's values of the space's
    # parameters, e.g. an earlier study's best.yaml), so a new study can refine where another ended
    start_points: list[dict[str, Any]] = Field(default_factory=list)
    # mean: the mean score over scenarios and seeds. worst_relative: the largest ratio, over the training
    # scenarios, of the trial's mean score to the base configuration's (< 1: better in every scenario), so
    # a gain in one scenario cannot buy a loss in another (what "better without losing elsewhere" asks).
    # target_guarded: the first scenario's ratio to the base configuration, plus GUARD_PENALTY times every
    # other training scenario's excess over the base (ratio - 1 where > 1): the rule as an
    # objective (gain on the target, nothing else worse), where worst_relative also rewards gains elsewhere
    objective: Literal["mean", "worst_relative", "target_guarded"] = "mean"
    # target_guarded: a guarded scenario is charged only for the part of its excess beyond this share (the
    # issue's rule allows 5 % worse elsewhere; a smaller slack keeps a margin for the held-out seeds)
    guard_slack: float = Field(0.0, ge=0.0, le=0.5)

    def space(self) -> dict[str, ParamSpec]:
        return parse_space(yaml.safe_load(self.space_yaml), "tune.yaml space")


@dataclass
class StudyPaths:
    root: Path

    @property
    def spec(self) -> Path:
        return self.root / SPEC_FILE

    @property
    def db(self) -> Path:
        return self.root / DB_FILE

    @property
    def best(self) -> Path:
        return self.root / BEST_FILE

    @property
    def storage_file(self) -> Path:
        return self.root / STORAGE_FILE

    @property
    def server(self) -> str | None:
        """The database URL a ``--storage`` study recorded in the folder (None: the folder's SQLite)."""
        return self.storage_file.read_text().strip() if self.storage_file.exists() else None

    @property
    def storage_url(self) -> str:
        return self.server or f"sqlite:///{self.db.resolve()}"


def check_storage_url(url: str) -> str:
    """``--storage URL``: a PostgreSQL database URL (SQLAlchemy's form, as Optuna takes it), else a TuneError.
    A URL without a driver (``postgresql://``) gets psycopg2, the 'tune' extra's (SQLAlchemy's default for it
    changes between versions)."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    hint = "expected postgresql+psycopg2://USER[:PASSWORD]@HOST[:PORT]/DATABASE"
    try:
        u = make_url(url.strip())
    except ArgumentError:
        raise TuneError(f"--storage {url!r}: not a database URL ({hint})") from None
    if u.get_backend_name() != "postgresql":
        raise TuneError(f"--storage {show_url(url)}: not a PostgreSQL URL ({hint}; without --storage the study "
                        "lives in the folder's SQLite file)")
    if not u.database:
        raise TuneError(f"--storage {show_url(url)}: names no database ({hint})")
    if u.drivername == "postgresql":
        return u.set(drivername="postgresql+psycopg2").render_as_string(hide_password=False)
    return url.strip()


def show_url(url: str) -> str:
    """The URL with its password hidden (for messages and logs)."""
    from sqlalchemy.engine import make_url

    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        return "<the --storage URL>"


def _server_name(url: str) -> str:
    from sqlalchemy.engine import make_url

    u = make_url(url)
    return f"{u.host or 'localhost'}:{u.port or 5432}"


def requeue_stale(study, trial) -> None:
    """A server study's trial whose worker went silent (heartbeat): queue its parameters again (if complete)."""
    space = study._storage.get_study_system_attrs(study._study_id).get(STUDY_ATTR, {}).get("spec", {}).get("space_yaml")
    full = space is None or set(trial.params) == set(parse_space(yaml.safe_load(space), "tune.yaml space"))
    if trial.params and full:
        study.enqueue_trial(trial.params, user_attrs={"requeued_from": trial.number})


def storage(paths: StudyPaths, url: str | None = None):
    """The study's Optuna storage: the folder's SQLite file, or the PostgreSQL database of ``url`` (or the one
    the folder recorded); a database that cannot be reached is a one-line TuneError naming the server."""
    import inspect
    import warnings

    import optuna
    import sqlalchemy
    from sqlalchemy.exc import SQLAlchemyError

    url = url or paths.storage_url
    if url.startswith("sqlite:"):
        # several worker processes write to one SQLite file: wait for the lock instead of failing at once
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 120}})
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)  # the heartbeat
    where = f"the PostgreSQL server {_server_name(url)} (--storage {show_url(url)})"
    # the stale-trial callback's argument was renamed in Optuna 4.9
    stale = "heartbeat_stale_trial_callback" if "heartbeat_stale_trial_callback" in \
        inspect.signature(optuna.storages.RDBStorage).parameters else "failed_trial_callback"
    engine_kwargs = {"connect_args": {"connect_timeout": 10}, "pool_pre_ping": True}
    try:
        # Optuna creates its tables when they are missing, and two processes doing so at once on a new
        # database collide (a duplicate key in PostgreSQL's catalogue): one at a time, under an advisory lock
        lock = sqlalchemy.create_engine(url, **engine_kwargs)
        try:
            with lock.connect() as con:
                con.execute(sqlalchemy.text("SELECT pg_advisory_lock(:k)"), {"k": _TABLES_LOCK})
                return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs, heartbeat_interval=HEARTBEAT_S,
                                                  grace_period=GRACE_S, **{stale: requeue_stale})
        finally:
            lock.dispose()  # its connection's end releases the lock
    except ImportError as exc:
        cause = f" ({exc.__cause__ or exc})"
        raise TuneError(f"cannot use {where}: no database driver{cause}: use postgresql+psycopg2:// with "
                        "psycopg2-binary installed (the 'tune' extra)") from None
    except SQLAlchemyError as exc:
        detail = str(getattr(exc, "orig", None) or exc).strip().splitlines()
        raise TuneError(f"cannot use {where}: {detail[0] if detail else type(exc).__name__}") from None


def load_study(root: str | Path):
    """The Optuna study of a study folder (read or resume)."""
    import optuna

    paths = StudyPaths(Path(root))
    if not paths.db.exists() and not paths.storage_file.exists():
        raise TuneError(f"{root}: no {DB_FILE} or {STORAGE_FILE} (not a t2e tune study folder)")
    return optuna.load_study(study_name=STUDY_NAME, storage=storage(paths))


def make_sampler(spec: StudySpec, n_trials: int, offset: int):
    """The spec's sampler, seeded by the study seed and ``offset`` (finished trials and worker index) so a
    resumed or second worker does not replay the first one's random proposals."""
    import warnings

    import optuna

    # multivariate TPE and the constant liar (pending trials of other workers count as bad) are "experimental"
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    seed = spec.seed * 1_000_003 + offset
    startup = max(3, min(10, n_trials // 3))
    if spec.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=startup, multivariate=True,
                                          constant_liar=True)
    if spec.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=startup, warn_independent_sampling=False)
    if spec.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise TuneError(f"--sampler {spec.sampler!r}: tpe | cmaes | random")



def finished_count(study) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))
