"""The task of one campaign episode, wherever it runs: in the campaign's process, in a local worker
process, or as a Ray task on a node that does not see the campaign folder.

Every episode's run folder gets ``worker.json``: the peak resident memory of the process that ran it
(``getrusage(RUSAGE_SELF).ru_maxrss`` after the episode), its host and pid, and where it ran.

On Ray (:func:`run_episode_packed`) the episode runs in a temporary folder on the node, its files come
back as one tar archive (through Ray's object store, MCAP and views included) and the temporary folder is
removed; the driver writes the archive into the campaign's ``ep<ID>/`` with :func:`unpack_run_folder`, in
one rename, so a folder is either the whole run or absent. Nodes need talk2escape installed, nothing shared.
"""

from __future__ import annotations

import io
import json
import os
import resource
import shutil
import socket
import sys
import tarfile
import tempfile
from pathlib import Path

from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import Episode

RENDER_THREADS_PER_WORKER = "0"  # LP_NUM_THREADS in a parallel campaign's workers (unless already set)

METRICS_FILE = "metrics.json"
WORKER_FILE = "worker.json"
INCOMING_PREFIX = ".incoming-"  # a run folder being written by the driver: ``DIR/.incoming-ep<ID>``


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB (ru_maxrss is KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return round(peak / (1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0), 1)


def write_worker_info(run_dir: Path, backend: str, **extra) -> dict:
    info = {"peak_rss_mb": peak_rss_mb(), "host": socket.gethostname(), "pid": os.getpid(), "backend": backend,
            **extra}
    (Path(run_dir) / WORKER_FILE).write_text(json.dumps(info, indent=2))
    return info


def read_worker_info(run_dir: Path) -> dict | None:
    try:
        return json.loads((Path(run_dir) / WORKER_FILE).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def run_episode_task(cfg_data: dict, episode_data: dict, run_dir: str, backend: str = "serial",
                     worker: dict | None = None) -> dict:
    """Run one episode from plain data into ``run_dir`` (started from scratch) and return its metrics;
    ``worker.json`` records this process's peak memory after it (in-process, that of the whole campaign)."""
    from talk2escape.mission.episode import EpisodeRunner

    if backend != "serial":
        # one episode per core: Mesa's software rasteriser draws in the episode's own thread instead of
        # spreading each frame over threads that compete with the other workers' episodes (the same
        # pixels; a depth frame costs a quarter less CPU). Read when the first GL context is made.
        os.environ.setdefault("LP_NUM_THREADS", RENDER_THREADS_PER_WORKER)
    cfg = RunConfig.from_dict(cfg_data)
    episode = Episode.model_validate(episode_data)
    path = Path(run_dir)
    if path.exists():  # died half-way before: start that episode again from scratch
        shutil.rmtree(path)
    metrics = EpisodeRunner(cfg, episode, path).run().metrics
    write_worker_info(path, backend, **(worker or {}))
    return metrics


# ---- Ray: run on the node, return the files ------------------------------------------------------
def pack_run_folder(run_dir: Path) -> bytes:
    """The folder's files as an uncompressed tar (the MCAP and the PNG views are compressed already)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        for p in sorted(Path(run_dir).rglob("*")):
            if p.is_file() and not p.is_symlink():
                tar.add(p, arcname=str(p.relative_to(run_dir)), recursive=False)
    return buf.getvalue()


def run_episode_packed(cfg_data: dict, episode_data: dict) -> dict:
    """The Ray task: run the episode in a temporary folder on this node and return its files.

    Returns ``{"metrics": ..., "worker": ..., "archive": tar bytes}``. The node's temporary folder goes
    away whatever happens; nothing is written where the driver's campaign folder lives."""
    node = None
    try:
        import ray

        node = ray.get_runtime_context().get_node_id()
    except Exception:  # noqa: BLE001 - also callable outside Ray (tests)
        pass
    work = Path(tempfile.mkdtemp(prefix="t2e-ep-"))
    try:
        run_dir = work / "run"
        metrics = run_episode_task(cfg_data, episode_data, str(run_dir), backend="ray",
                                   worker={"node_id": node, "workdir": str(work)})
        return {"metrics": metrics, "worker": read_worker_info(run_dir), "archive": pack_run_folder(run_dir)}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def unpack_run_folder(archive: bytes, run_dir: Path) -> None:
    """Write a returned run folder as ``run_dir`` in one rename (replacing what was there); its
    ``metrics.json`` names ``run_dir`` instead of the node's temporary folder."""
    run_dir = Path(run_dir)
    incoming = run_dir.parent / f"{INCOMING_PREFIX}{run_dir.name}"
    if incoming.exists():
        shutil.rmtree(incoming)
    incoming.mkdir(parents=True)
    try:
        with tarfile.open(fileobj=io.BytesIO(archive), mode="r") as tar:
            for member in tar.getmembers():
                target = (incoming / member.name).resolve()
                if not member.isfile() or not target.is_relative_to(incoming.resolve()):
                    raise ValueError(f"run folder archive: unexpected entry {member.name!r}")
            tar.extractall(incoming)
        metrics_path = incoming / METRICS_FILE
        if metrics_path.exists():
            m = json.loads(metrics_path.read_text())
            if "run_dir" in m:
                m["run_dir"] = str(run_dir)
                metrics_path.write_text(json.dumps(m, indent=2))
        if run_dir.exists():
            shutil.rmtree(run_dir)
        incoming.rename(run_dir)
    finally:
        if incoming.exists():
            shutil.rmtree(incoming, ignore_errors=True)
