"""Campaigns: many episodes into one folder, resumable, serial or parallel, with aggregate metrics.

    DIR/config.yaml            the campaign's configuration (every episode runs with it, its seed
                               replaced by the episode's own: see :func:`episode_seed`)
    DIR/ep<ID>/...             one run folder per episode (see mission/recorder.py), with worker.json: the
                               peak memory (RSS) of the process that ran it, its host and pid
    DIR/ep<ID>/failed.json     an episode whose worker died or raised twice: its error (no metrics.json)
    DIR/summary.json           per-episode metrics, the means over the episodes that ran (SR, OSR, SPL,
                               NE, TL, nDTW, SDTW, Count, Rate), the failed episodes with their errors, and
                               ``memory``: max and mean peak RSS per worker over the finished episodes

An episode counts as done once its ``metrics.json`` exists and its status is not ``aborted_mllm``;
re-running the same command skips done episodes and re-runs the others from scratch (a folder left by
a killed run, a failed episode, one the MLLM gave up on), so a killed campaign never counts an
episode twice and loses at most the episodes that were running.

Scheduling (:func:`run_tasks`, shared by campaigns and grids): ``workers=1`` runs the episodes in
this process; ``workers=N`` runs each in its own local process (spawned, at most N at a time);
``backend="ray"`` runs each as a Ray task (``ray.init()`` locally, or ``ray_address``: ``HOST:PORT`` or
``auto`` for a running cluster), at most N at a time. A Ray task runs its episode in a temporary folder on
its node and returns the folder's files, which the driver writes into ``DIR/ep<ID>/``: the nodes need no
shared file system (:mod:`.worker`). Every backend takes the next episode from one queue, longest first
(:func:`longest_first`), so a long episode does not start last while the other workers idle.

A worker that raises is retried once, then the episode is recorded as failed with its error; on Ray a
task whose worker or node died is re-run by Ray (``RAY_SYSTEM_RETRIES`` times) on a live node. An episode
counts once: its folder is written (one rename) and booked only when its task's result reaches the
driver, whatever ran before. Each episode's seed comes from the campaign seed and its id, so the results
do not depend on the scheduling.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import multiprocessing as mp
from multiprocessing.connection import wait as wait_for_processes
import os
import shutil
import statistics
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from talk2escape.campaign.folder import CampaignError, FolderLock, watch_parent
from talk2escape.campaign.worker import (INCOMING_PREFIX, METRICS_FILE, read_worker_info, run_episode_packed,
                                         run_episode_task, unpack_run_folder)
from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import Episode
from talk2escape.navigation.metrics import aggregate

FAILED_FILE = "failed.json"
RETRIES = 1  # a dead or raising worker is retried this many times, then the episode is recorded as failed
RAY_SYSTEM_RETRIES = 3  # on Ray, a task whose worker process or node died is re-run this many times by Ray


def episode_seed(campaign_seed: int, episode_id) -> int:
    """The seed of one episode: from the campaign seed and the episode id (not from the scheduling)."""
    digest = hashlib.sha256(f"{campaign_seed}:{episode_id}".encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def episode_config(cfg: RunConfig, episode_id) -> RunConfig:
    return cfg.with_overrides({"seed": episode_seed(cfg.seed, episode_id)})


@dataclass
class EpisodeTask:
    """One episode of one campaign folder."""

    cfg: RunConfig  # the episode's configuration (its own seed)
    episode: Episode
    run_dir: Path
    label: str = ""  # condition name in a grid, for the progress line
    attempts: int = 0
    errors: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return f"{self.label + '/' if self.label else ''}ep{self.episode.episode_id}"


def read_done(run_dir: Path) -> dict | None:
    """The episode's metrics if it finished (and was not aborted for the MLLM), else None."""
    try:
        m = json.loads((run_dir / METRICS_FILE).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return None if m.get("status") == "aborted_mllm" else m


# ---- the order of the queue ----------------------------------------------------------------------
def expected_cost(episode: Episode) -> float:
    """How long an episode is expected to run, as the length of its way to the goal in metres: the
    geodesic distance (``info``), else the reference path's length, else the start-goal distance."""
    for key in ("geodesic_distance", "path_length"):
        value = episode.info.get(key)
        if isinstance(value, (int, float)) and math.isfinite(value):
            return float(value)
    ref = episode.reference_path
    if len(ref) >= 2:
        return float(sum(math.dist(a, b) for a, b in zip(ref, ref[1:])))
    return float(math.dist(episode.start_position, episode.goals[0].position))


def longest_first(tasks: Sequence[EpisodeTask]) -> list[EpisodeTask]:
    """The queue, longest expected episode first (:func:`expected_cost`): with one queue and N workers, a
    long episode taken last would run alone at the end. Ties keep their order, and the tasks of one
    episode (the conditions of a grid) stay together, so a grid stopped half-way leaves whole episodes."""
    first: dict[str, int] = {}
    for i, t in enumerate(tasks):
        first.setdefault(str(t.episode.episode_id), i)
    return sorted(tasks, key=lambda t: (-expected_cost(t.episode), first[str(t.episode.episode_id)]))


# ---- the local worker process --------------------------------------------------------------------
def _local_worker(cfg_data: dict, episode_data: dict, run_dir: str, parent_pid: int) -> None:
    watch_parent(parent_pid)
    try:
        run_episode_task(cfg_data, episode_data, run_dir, backend="local")
    except BaseException as exc:  # reported to the campaign through the folder, then exit non-zero
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        (Path(run_dir) / "worker_error.txt").write_text(
            f"{type(exc).__name__}: {exc}\n\n{traceback.format_exc()}")
        sys.exit(1)


# ---- progress ------------------------------------------------------------------------------------
class Progress:
    """Episodes done / running / failed with an ETA (tqdm on stderr), plus text lines for logs."""

    def __init__(self, total: int, already: int, log: Callable[[str], None], bar: bool):
        self.log, self.total = log, total
        self.done, self.running, self.failed = already, 0, 0
        self._bar = None
        if bar:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=already, unit="ep", file=sys.stderr, dynamic_ncols=True,
                             smoothing=0.0, desc="episodes")
        self._refresh()

    def _refresh(self) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(f"running={self.running} failed={self.failed}")

    def started(self, task: EpisodeTask) -> None:
        self.running += 1
        self.log(f"{task.name}: running (attempt {task.attempts})")
        self._refresh()

    def finished(self, task: EpisodeTask, ok: bool, msg: str = "") -> None:
        self.running -= 1
        if ok:
            self.done += 1
        else:
            self.failed += 1
        self.log(f"{task.name}: {'done' if ok else 'failed'}{' - ' + msg if msg else ''} "
                 f"[{self.done}/{self.total} done, {self.running} running, {self.failed} failed]")
        if self._bar is not None:
            self._bar.update(1)
        self._refresh()

    def retry(self, task: EpisodeTask, msg: str) -> None:
        self.running -= 1
        self.log(f"{task.name}: {msg}; retrying once")
        self._refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


# ---- schedulers ----------------------------------------------------------------------------------
def _record_failure(task: EpisodeTask) -> None:
    task.run_dir.mkdir(parents=True, exist_ok=True)
    (task.run_dir / FAILED_FILE).write_text(json.dumps(
        {"episode_id": task.episode.episode_id, "attempts": task.attempts, "errors": task.errors}, indent=2))


def _outcome(task: EpisodeTask, error: str | None, progress: Progress, queue: list[EpisodeTask]) -> None:
    """Book one finished attempt: done, retried once, or failed."""
    if error is None and (task.run_dir / METRICS_FILE).exists():
        m = json.loads((task.run_dir / METRICS_FILE).read_text())
        if m.get("status") == "aborted_mllm":
            task.errors.append("aborted_mllm: the MLLM stopped answering")
            progress.finished(task, False, "aborted_mllm")
        else:
            progress.finished(task, True)
        return
    task.errors.append(error or "the worker ended without metrics.json")
    if task.attempts <= RETRIES:
        progress.retry(task, task.errors[-1])
        queue.insert(0, task)
    else:
        _record_failure(task)
        progress.finished(task, False, task.errors[-1])


def _run_serial(tasks: list[EpisodeTask], progress: Progress) -> None:
    queue = list(tasks)
    while queue:
        task = queue.pop(0)
        task.attempts += 1
        progress.started(task)
        try:
            run_episode_task(task.cfg.model_dump(mode="json"), task.episode.model_dump(mode="json"), str(task.run_dir),
                             backend="serial")
            error = None
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - recorded with the episode, the campaign goes on
            error = f"{type(exc).__name__}: {exc}"
        _outcome(task, error, progress, queue)


def _run_local(tasks: list[EpisodeTask], workers: int, progress: Progress) -> None:
    ctx = mp.get_context("spawn")  # a fresh interpreter per episode: no GL context or thread is inherited
    queue = list(tasks)
    running: dict[int, tuple[mp.Process, EpisodeTask]] = {}
    try:
        while queue or running:
            while queue and len(running) < workers:
                task = queue.pop(0)
                task.attempts += 1
                (task.run_dir / "worker_error.txt").unlink(missing_ok=True)
                proc = ctx.Process(target=_local_worker, name=f"t2e-{task.name}", daemon=False,
                                   args=(task.cfg.model_dump(mode="json"), task.episode.model_dump(mode="json"),
                                         str(task.run_dir), os.getpid()))
                proc.start()
                running[proc.sentinel] = (proc, task)
                progress.started(task)
            ready = wait_for_processes(list(running), timeout=1.0)
            for sentinel in ready:
                proc, task = running.pop(sentinel)
                proc.join()
                error = None
                if proc.exitcode != 0:
                    err_file = task.run_dir / "worker_error.txt"
                    if err_file.exists():
                        error = err_file.read_text().splitlines()[0]
                    elif proc.exitcode is not None and proc.exitcode < 0:
                        error = f"the worker died (signal {-proc.exitcode})"
                    else:
                        error = f"the worker exited with code {proc.exitcode}"
                _outcome(task, error, progress, queue)
    finally:
        for proc, _ in running.values():  # interrupted: stop the workers of this campaign
            proc.kill()
            proc.join()


def _ray_error(exc: Exception) -> tuple[str, bool]:
    """A failed Ray task's error line, and whether it is a system failure Ray retried already (a dead worker
    process or node, a lost result) rather than the episode raising (which the campaign retries once)."""
    import ray.exceptions as rex

    if isinstance(exc, rex.RayTaskError):
        cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else exc
        text = str(cause).splitlines()[0] if str(cause) else ""
        return f"{type(cause).__name__}: {text}", False
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}", True


def _run_ray(tasks: list[EpisodeTask], workers: int, progress: Progress, address: str | None) -> None:
    try:
        import ray
    except ImportError:
        raise CampaignError("--backend ray needs the 'ray' package: pip install 'talk2escape[campaign]'") from None
    if not ray.is_initialized():
        kwargs = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
        try:
            ray.init(log_to_driver=False, **kwargs)
        except ConnectionError as exc:
            raise CampaignError(f"--ray-address {address}: {exc}") from None
    # one fresh worker process per episode (max_calls=1): no GL context carried over, and its peak RSS is the
    # episode's; Ray re-runs a task whose worker or node died; an exception comes back to be retried here
    remote = ray.remote(num_cpus=1, max_calls=1, max_retries=RAY_SYSTEM_RETRIES,
                        retry_exceptions=False)(run_episode_packed)
    # Ray prints cluster errors (a task re-run after its node died) to stdout: to stderr with them, so that
    # stdout stays the campaign's summary (t2e eval --json)
    with contextlib.redirect_stdout(sys.stderr):
        _ray_loop(ray, remote, list(tasks), workers, progress)


def _ray_loop(ray, remote, queue: list[EpisodeTask], workers: int, progress: Progress) -> None:
    """At most ``workers`` tasks in flight, the next one from the queue as one ends. Exactly once: a task has
    at most one ref in flight (taken off the queue when submitted, queued again only after that ref failed),
    and it is booked only here, once its ref's result has reached the driver and its folder is written."""
    running: dict = {}
    try:
        while queue or running:
            while queue and len(running) < workers:
                task = queue.pop(0)
                task.attempts += 1
                ref = remote.remote(task.cfg.model_dump(mode="json"), task.episode.model_dump(mode="json"))
                running[ref] = task
                progress.started(task)
            ready, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
            for ref in ready:
                task = running.pop(ref)
                error = None
                try:
                    result = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - recorded with the episode, the campaign goes on
                    error, system = _ray_error(exc)
                    if system:  # Ray has re-run it RAY_SYSTEM_RETRIES times already
                        task.attempts = RETRIES + 1
                else:
                    unpack_run_folder(result["archive"], task.run_dir)
                _outcome(task, error, progress, queue)
    finally:
        for ref in running:  # interrupted: stop this campaign's tasks on the cluster
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - finished or gone already
                pass


def run_tasks(tasks: Sequence[EpisodeTask], workers: int = 1, backend: str = "local", ray_address: str | None = None,
              progress: Callable[[str], None] | None = None, bar: bool = False, already_done: int = 0) -> None:
    """Run episode tasks (any campaign folders), longest first: in this process, in local processes, or on Ray."""
    if workers < 1:
        raise CampaignError(f"--workers must be >= 1, got {workers}")
    if backend not in ("local", "ray"):
        raise CampaignError(f"--backend must be local or ray, got {backend!r}")
    prog = Progress(len(tasks) + already_done, already_done, progress or (lambda m: None), bar)
    queue = longest_first(tasks)
    try:
        if backend == "ray":
            _run_ray(queue, workers, prog, ray_address)
        elif workers == 1:
            _run_serial(queue, prog)
        else:
            _run_local(queue, workers, prog)
    finally:
        prog.close()


# ---- campaign folders ----------------------------------------------------------------------------
def prepare_campaign(cfg: RunConfig, episodes: Sequence[Episode], out: Path, label: str = "") -> list[EpisodeTask]:
    """Check or write ``out/config.yaml``; return the tasks of the episodes not done yet."""
    out.mkdir(parents=True, exist_ok=True)
    saved = out / "config.yaml"
    if saved.exists():
        previous = RunConfig.load(saved)
        if previous != cfg:
            raise CampaignError(f"{saved}: this campaign folder was started with another configuration; "
                                "use a new --out or the same configuration to resume")
    cfg.save(out)
    for stale in out.glob(f"{INCOMING_PREFIX}ep*"):  # a driver killed while writing a returned folder
        shutil.rmtree(stale, ignore_errors=True)
    tasks = []
    for ep in episodes:
        run_dir = out / f"ep{ep.episode_id}"
        if read_done(run_dir) is None:
            tasks.append(EpisodeTask(episode_config(cfg, ep.episode_id), ep, run_dir, label=label))
    return tasks


def memory_summary(workers: dict[str, dict]) -> dict:
    """Max and mean peak RSS per worker over episodes' ``worker.json`` (episode id -> worker info)."""
    peaks = {k: float(w["peak_rss_mb"]) for k, w in workers.items() if isinstance(w.get("peak_rss_mb"), (int, float))}
    if not peaks:
        return {"workers": 0}
    return {"workers": len(peaks), "peak_rss_mb_max": round(max(peaks.values()), 1),
            "peak_rss_mb_mean": round(statistics.fmean(peaks.values()), 1),
            "hosts": sorted({str(workers[k].get("host")) for k in peaks}), "peak_rss_mb": peaks}


def summarize(out: Path, episodes: Sequence[Episode]) -> dict:
    """``summary.json`` of a campaign folder: rows in episode order, failures listed apart."""
    rows, failed, workers = [], [], {}
    for ep in episodes:
        run_dir = out / f"ep{ep.episode_id}"
        m = read_done(run_dir)
        if m is not None:
            rows.append(m)
            if (w := read_worker_info(run_dir)) is not None:
                workers[str(ep.episode_id)] = w
            continue
        entry = {"episode_id": ep.episode_id}
        if (run_dir / FAILED_FILE).exists():
            entry.update(json.loads((run_dir / FAILED_FILE).read_text()))
        elif (run_dir / METRICS_FILE).exists():
            entry["errors"] = ["aborted_mllm: the MLLM stopped answering"]
        else:
            entry["errors"] = ["not run"]
        failed.append(entry)
    summary = {"episodes": [r["episode_id"] for r in rows], "mean": aggregate(rows),
               "falls": sum(bool(r.get("fell")) for r in rows),  # episodes ended by a fall (not recovered)
               "falls_total": sum(int(r.get("falls", int(bool(r.get("fell"))))) for r in rows),
               "recoveries": sum(int(r.get("recoveries", 0)) for r in rows), "failed": failed,
               "memory": memory_summary(workers), "per_episode": rows}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def run_campaign(cfg: RunConfig, episodes: Sequence[Episode], out: Path,
                 progress: Callable[[str], None] | None = None, workers: int = 1, backend: str = "local",
                 ray_address: str | None = None, bar: bool = False) -> dict:
    out = Path(out)
    progress = progress or (lambda m: None)
    with FolderLock(out):
        tasks = prepare_campaign(cfg, episodes, out)
        skipped = len(episodes) - len(tasks)
        if skipped:
            progress(f"{skipped} of {len(episodes)} episodes done before, skipped")
        run_tasks(tasks, workers, backend, ray_address, progress, bar, already_done=skipped)
        return summarize(out, episodes)


# ---- grids ---------------------------------------------------------------------------------------
def parse_matrix(items: Sequence[str]) -> dict[str, list]:
    """``["dialogue.trigger=none,deviation", "navigation.agent=navgpt,mapgpt"]`` -> {key: [values]}."""
    import yaml

    axes: dict[str, list] = {}
    for item in items:
        if "=" not in item:
            raise CampaignError(f"--matrix {item!r}: expected KEY=V1,V2,...")
        key, raw = item.split("=", 1)
        values = [yaml.safe_load(v) for v in raw.split(",") if v.strip()]
        if not values:
            raise CampaignError(f"--matrix {item!r}: no values")
        axes[key.strip()] = values
    return axes


def load_grid(path: Path) -> dict[str, list]:
    """A grid file: YAML mapping of configuration field -> list of values (or one value)."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such grid file") from None
    except yaml.YAMLError as exc:
        raise CampaignError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict) or not data:
        raise CampaignError(f"{path}: expected a mapping of configuration fields to lists of values")
    return {str(k): (v if isinstance(v, list) else [v]) for k, v in data.items()}


_ALIASES = {"agent": "navigation.agent", "trigger": "dialogue.trigger", "faults": "faults.preset",
            "oracle": "dialogue.oracle", "mllm": "mllm.backend"}


def grid_conditions(axes: dict[str, list]) -> list[tuple[str, dict]]:
    """The cross product as (folder name, overrides), e.g. ('agent=mapgpt__trigger=none', {...})."""
    import itertools

    keys = list(axes)
    out, seen = [], set()
    for combo in itertools.product(*(axes[k] for k in keys)):
        pairs = list(zip(keys, combo))
        if any(_ALIASES.get(k, k) == "dialogue.trigger" and v == "none" for k, v in pairs):
            # without dialogue the oracle is never asked: one no-dialogue condition serves every oracle (the
            # report pairs it with each), so it is not run once per oracle
            pairs = [(k, v) for k, v in pairs if _ALIASES.get(k, k) != "dialogue.oracle"]
        name = "__".join(f"{k.split('.')[-1] if k not in _ALIASES else k}={v}" for k, v in pairs)
        name = "".join(c if c.isalnum() or c in "=._-" else "-" for c in name)
        if name in seen:
            continue
        seen.add(name)
        out.append((name, {_ALIASES.get(k, k): v for k, v in pairs}))
    return out


def run_grid(cfg: RunConfig, episodes: Sequence[Episode], out: Path, axes: dict[str, list],
             progress: Callable[[str], None] | None = None, workers: int = 1, backend: str = "local",
             ray_address: str | None = None, bar: bool = False) -> dict:
    """Every condition of the grid over one episode set: one campaign sub-folder per condition, all
    episodes of all conditions scheduled together."""
    from talk2escape.config import ConfigError

    out = Path(out)
    progress = progress or (lambda m: None)
    conditions = grid_conditions(axes)
    with FolderLock(out):
        tasks, folders = [], []
        for name, overrides in conditions:
            try:
                ccfg = cfg.with_overrides(overrides)
            except ConfigError as exc:
                raise CampaignError(f"grid condition {name}: {exc}") from None
            folders.append((name, overrides, out / name))
            tasks += prepare_campaign(ccfg, episodes, out / name, label=name)
        # episode-major order (run_tasks keeps it, longest episode first): a grid stopped half-way leaves
        # whole episodes (every condition), which pair
        order = {str(ep.episode_id): i for i, ep in enumerate(episodes)}
        tasks.sort(key=lambda t: order[str(t.episode.episode_id)])
        total = len(conditions) * len(episodes)
        if total - len(tasks):
            progress(f"{total - len(tasks)} of {total} episodes done before, skipped")
        run_tasks(tasks, workers, backend, ray_address, progress, bar, already_done=total - len(tasks))
        grid = {"axes": axes, "conditions": []}
        for name, overrides, folder in folders:
            summary = summarize(folder, episodes)
            grid["conditions"].append({"name": name, "overrides": overrides, "folder": str(folder),
                                       "mean": summary["mean"], "failed": len(summary["failed"]),
                                       "memory": {k: v for k, v in summary["memory"].items() if k != "peak_rss_mb"}})
        (out / "grid.json").write_text(json.dumps(grid, indent=2))
        return grid
