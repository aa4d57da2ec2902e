"""t2e tune --storage: a study's trials in a real PostgreSQL server on loopback, shared by two `t2e tune`
processes with their own study folders (as on two machines), then resumed; other settings and a server that
cannot be reached are refused in one line."""

from __future__ import annotations

import glob
import json
import os
import pwd
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPACE = "params:\n  locomotion.raibert_k: {low: 0.04, high: 0.2}\n"  # the default (about 0.058) is inside: trial 0
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _pg_bindir() -> Path | None:
    """The folder of the server's initdb and pg_ctl (on PATH, else Debian's /usr/lib/postgresql/N/bin)."""
    found = shutil.which("initdb")
    dirs = ([Path(os.path.realpath(found)).parent] if found else []) + \
        [Path(d) for d in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)]
    for d in dirs:
        if (d / "initdb").exists() and (d / "pg_ctl").exists():
            return d
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def pg_url():
    """A throw-away PostgreSQL server on 127.0.0.1 (trust auth) with an empty database; stopped afterwards."""
    bindir = _pg_bindir()
    if bindir is None:
        pytest.skip("no PostgreSQL server here (initdb, pg_ctl): apt-get install postgresql")
    pytest.importorskip("psycopg2", reason="no PostgreSQL driver: pip install psycopg2-binary (the 'tune' extra)")
    import psycopg2

    tmp = Path(tempfile.mkdtemp(prefix="t2e-pg-"))  # short: the server's socket lives here too
    as_user: list[str] = []
    if os.geteuid() == 0:  # initdb and postgres refuse to run as root: run them as an unprivileged user
        user = next((u for u in ("postgres", "nobody") if _has_user(u)), None)
        if user is None or shutil.which("runuser") is None:
            pytest.skip("running as root without a `postgres`/`nobody` user and runuser to start the server as")
        pw = pwd.getpwnam(user)
        os.chown(tmp, pw.pw_uid, pw.pw_gid)
        as_user = ["runuser", "-u", user, "--"]
    data, port = tmp / "data", _free_port()
    ctl = [*as_user, str(bindir / "pg_ctl"), "-D", str(data)]
    try:
        subprocess.run([*as_user, str(bindir / "initdb"), "-D", str(data), "-U", "postgres", "--auth=trust",
                        "-E", "UTF8", "--no-sync"], check=True, capture_output=True, timeout=120)
        started = subprocess.run([*ctl, "-o", f"-p {port} -k {tmp} -c listen_addresses=127.0.0.1 -c fsync=off",
                                  "-l", str(tmp / "log"), "-w", "-t", "90", "start"],
                                 capture_output=True, text=True, timeout=120)
        assert started.returncode == 0, started.stdout + started.stderr + (tmp / "log").read_text()
        con = psycopg2.connect(host="127.0.0.1", port=port, user="postgres", dbname="postgres")
        con.autocommit = True
        con.cursor().execute("CREATE DATABASE t2e")
        con.close()
        yield f"postgresql+psycopg2://postgres@127.0.0.1:{port}/t2e"
    finally:
        subprocess.run([*ctl, "-m", "immediate", "-w", "stop"], capture_output=True, timeout=60)
        shutil.rmtree(tmp, ignore_errors=True)


def _has_user(name: str) -> bool:
    try:
        pwd.getpwnam(name)
        return True
    except KeyError:
        return False


def _tune(space: Path, folder: Path, url: str, trials: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "talk2escape.cli.main", "tune", "--space", str(space), "--scenarios", "tiny",
            "--train-seeds", "0", "--heldout-seeds", "100", "--sampler", "random", "--trials", str(trials),
            "--study", str(folder), "--storage", url, "--no-report", "--no-progress", "--json", *extra]


def _summary(stdout: str) -> dict:
    return json.loads(stdout[stdout.index("{"):])


@pytest.mark.timeout(900)
def test_two_processes_share_a_server_study_and_it_resumes(pg_url, tmp_path):
    import optuna

    space = tmp_path / "space.yaml"
    space.write_text(SPACE)
    n = 4
    # two `t2e tune` at once, each with its own study folder (as on two machines), one study in the server
    procs = [subprocess.Popen(_tune(space, tmp_path / f"m{k}", pg_url, n), env=ENV, cwd=tmp_path, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for k in (0, 1)]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
    runs = [_summary(out)["this_run"]["trials_finished"] for out, _ in outs]
    study = optuna.load_study(study_name="tune", storage=pg_url)
    trials = study.trials
    finished = [t for t in trials if t.state.name in ("COMPLETE", "PRUNED")]
    assert all(t.state.name == "COMPLETE" for t in trials)
    assert n <= len(finished) <= n + 1  # the other process may finish one more when both end together
    assert len({t.number for t in trials}) == len(trials)  # each trial once
    assert sum(runs) == len(finished)  # each finished trial was run (and counted) by exactly one process
    assert [sum(t.user_attrs["pid"] == p.pid for t in finished) for p in procs] == runs  # in its own process
    assert sum(bool(t.user_attrs.get("baseline")) for t in trials) == 1  # the baseline queued by one of them
    assert len({t.params["locomotion.raibert_k"] for t in trials}) == len(trials)  # no proposal run twice
    for k in (0, 1):  # each folder has its run's files and remembers the server; no SQLite file
        folder = tmp_path / f"m{k}"
        assert (folder / "storage.url").read_text().strip() == pg_url and not (folder / "study.db").exists()
        assert (folder / "tune.yaml").exists() and (folder / "config.yaml").exists()
    before = {t.number: t.values for t in finished}

    # the same command with more trials goes on where the study stopped
    again = subprocess.run(_tune(space, tmp_path / "m0", pg_url, len(finished) + 2), env=ENV, cwd=tmp_path,
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    after = [t for t in optuna.load_study(study_name="tune", storage=pg_url).trials
             if t.state.name in ("COMPLETE", "PRUNED")]
    assert len(after) == len(finished) + 2 and _summary(again.stdout)["this_run"]["trials_finished"] == 2
    assert {t.number: t.values for t in after if t.number in before} == before  # nothing re-run
    from talk2escape.tuning.study import load_study

    assert len(load_study(tmp_path / "m0").trials) == len(after)  # the folder finds its study in the server

    # another study's settings against the same server study are refused, naming what differs
    other = subprocess.run(_tune(space, tmp_path / "m2", pg_url, 3)[:-1] + ["--train-seeds", "0,1"], env=ENV,
                           capture_output=True, text=True, timeout=300)
    assert other.returncode == 2 and "holds another study" in other.stderr and "train_seeds" in other.stderr
    assert "Traceback" not in other.stderr
    # and a SQLite folder is not moved to the server behind its back
    sqlite = tmp_path / "lite"
    sqlite.mkdir()
    (sqlite / "study.db").write_text("")
    moved = subprocess.run(_tune(space, sqlite, pg_url, 3), env=ENV, capture_output=True, text=True, timeout=300)
    assert moved.returncode == 2 and "SQLite" in moved.stderr and "Traceback" not in moved.stderr


def test_a_bad_url_or_unreachable_server_is_one_clear_line(tmp_path):
    pytest.importorskip("psycopg2")
    from talk2escape.tuning.study import TuneError, check_storage_url

    with pytest.raises(TuneError, match="not a PostgreSQL URL"):
        check_storage_url("sqlite:///x.db")
    with pytest.raises(TuneError, match="not a database URL"):
        check_storage_url("localhost:5432")
    space = tmp_path / "space.yaml"
    space.write_text(SPACE)
    port = _free_port()  # nothing listens there
    url = f"postgresql+psycopg2://t2e:secret@127.0.0.1:{port}/t2e"
    p = subprocess.run(_tune(space, tmp_path / "s", url, 2), env=ENV, capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0] and "secret" not in lines[0], p.stderr
    assert not (tmp_path / "s" / "tune.yaml").exists()  # nothing written: the fixed URL is accepted next time
