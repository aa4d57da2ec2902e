"""t2e tune: scores on a hand-made trajectory, the search space, a study killed and resumed, pruning."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from talk2escape.tuning.scenarios import (ScenarioError, Trajectory, load_scenarios, score_metrics, weighted_score)
from talk2escape.config import RunConfig, load_config
from talk2escape.tuning.search import run_study
from talk2escape.tuning.study import StudySpec, TuneError, apply_params, load_study, parse_space, start_point

ROOT = Path(__file__).resolve().parents[1]


def test_scores_of_a_hand_made_trajectory():
    # 4 ticks of 0.5 s; one foot (FR) in contact throughout, the others in the air
    n, dt = 4, 0.5
    tr = Trajectory.empty(n, dt)
    tr.t[:] = [0.5, 1.0, 1.5, 2.0]
    tr.cmd[:] = [0.5, 0.0, 1.0]
    tr.vel[:] = [[0.3, 0.1, 1.0], [0.5, -0.1, 1.0], [0.6, 0.1, 0.5], [0.0, 0.0, 0.0]]
    tr.scored[:] = [True, True, True, False]  # the last tick is not scored (settling)
    tr.rpy[:] = [[0.1, -0.2, 0.0], [-0.3, 0.1, 0.0], [0.0, 0.0, 0.0], [0.05, 0.05, 0.0]]
    tr.base_xy[:] = [[0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 5.0]]  # 5 m, then 0, then 1 m: 6 m walked
    tr.tau[:, 0] = [2.0, -2.0, 1.0, 0.0]
    tr.qd[:, 0] = [1.0, 3.0, -4.0, 5.0]  # |power| 2, 6, 4, 0 W -> 12 W x 0.5 s = 6 J
    tr.foot_contact[:, 0] = True
    tr.foot_xy[:, 0] = [[0.0, 0.0], [0.03, 0.04], [0.03, 0.04], [0.03, 0.05]]  # slides 0.05 + 0 + 0.01 m
    tr.foot_xy[:, 1] = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]  # in the air: swing, not slip
    tr.mpc_ms = [1.0, 3.0, 2.0]
    m = score_metrics(tr)
    # vx errors -0.2, 0, 0.1 -> sqrt(0.05/3); vy 0.1, -0.1, 0.1 -> 0.1; wz 0, 0, -0.5 -> sqrt(0.25/3)
    assert m["vx_rmse"] == pytest.approx(np.sqrt(0.05 / 3))
    assert m["vy_rmse"] == pytest.approx(0.1)
    assert m["wz_rmse"] == pytest.approx(np.sqrt(0.25 / 3))
    assert m["peak_roll"] == pytest.approx(0.3) and m["peak_pitch"] == pytest.approx(0.2)
    assert m["energy_j"] == pytest.approx(6.0)
    assert m["distance_m"] == pytest.approx(6.0)
    assert m["energy_per_m"] == pytest.approx(1.0)
    assert m["torque_rms"] == pytest.approx(np.sqrt((4 + 4 + 1) / 48))
    assert m["slip_m"] == pytest.approx(0.06)
    assert m["mpc_ms"] == pytest.approx(2.0)
    assert m["fall"] == 0.0
    w = {"vx_rmse": 1.0, "fall": 10.0, "energy_per_m": 0.5, "slip_m": 2.0}
    assert weighted_score(m, w) == pytest.approx(np.sqrt(0.05 / 3) + 0.5 + 0.12)
    tr.fell = True
    assert score_metrics(tr)["fall"] == 1.0
    # standing still: energy is divided by the 1 m floor, not by ~0 m
    tr.base_xy[:] = 0.0
    assert score_metrics(tr)["energy_per_m"] == pytest.approx(6.0)


def test_space_and_scenarios_refuse_bad_input(tmp_path):
    assert set(parse_space({"params": {"locomotion.q_weights[5]": {"low": 10, "high": 90, "log": True}}}))
    for bad, words in [({"params": {"locomotion.nope": {"low": 0, "high": 1}}}, "no field 'nope'"),
                       ({"params": {"camera.width": {"low": 1, "high": 2}}}, "only locomotion"),
                       ({"params": {"locomotion.q_weights": {"low": 1, "high": 2}}}, "is a tuple"),
                       ({"params": {"locomotion.mu": {"low": 0.5, "high": 0.2}}}, "low < high"),
                       ({"params": {"locomotion.mu": {"low": 0.1, "high": 5.0}}}, "not valid"),
                       ({"params": {"tracker.max_vx": {"low": 0.0, "high": 1.0, "log": True}}}, "log range")]:
        with pytest.raises(TuneError, match=words):
            parse_space(bad)
    cfg = apply_params(RunConfig(), {"locomotion.q_weights[5]": 77.0, "tracker.max_vx": 0.5})
    assert cfg.locomotion.q_weights[5] == 77.0 and cfg.locomotion.q_weights[4] == 20.0 and cfg.tracker.max_vx == 0.5
    s = load_scenarios()
    assert {"bench", "push", "friction_035", "slip_patch_025", "field", "payload_1kg", "payload_3kg",
            "field_payload_1kg", "stand_push", "goto", "corridor_door"} <= set(s.scenarios)
    with pytest.raises(ScenarioError, match="not in the scenarios file"):
        s.get("nope")
    bad = tmp_path / "s.yaml"
    bad.write_text("version: 1\nweights: {vx_rmse: 1}\nscenarios:\n  a: {profile: missing}\n")
    with pytest.raises(ScenarioError, match="profile 'missing' is not defined"):
        load_scenarios(bad)


def _t2e(*args: str) -> list[str]:
    return [sys.executable, "-m", "talk2escape.cli.main", *args]


def _states(db: Path) -> list[tuple[int, str]]:
    with sqlite3.connect(db, timeout=30) as con:
        return con.execute("SELECT number, state FROM trials ORDER BY number").fetchall()


def test_study_resumes_after_a_kill_and_writes_a_usable_best_yaml(tmp_path):
    """`t2e tune --space <(t2e tune example-space) --scenarios tiny --trials 3`, SIGKILLed after its first finished
    trial, then the same command again: no finished trial is evaluated twice, best.yaml is a run configuration."""
    study = tmp_path / "study"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    example = " ".join(_t2e("tune", "example-space"))
    cmd = " ".join(_t2e("tune", "--space", f"<({example})", "--scenarios", "tiny", "--trials", "3",
                        "--study", str(study), "--train-seeds", "0", "--heldout-seeds", "100", "--no-progress"))
    proc = subprocess.Popen(["bash", "-c", f"exec {cmd} --no-report"], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        if (study / "study.db").exists():
            try:
                if any(s == "COMPLETE" for _, s in _states(study / "study.db")):
                    break
            except sqlite3.OperationalError:  # tables not created yet
                pass
        assert proc.poll() is None, proc.stdout.read().decode()
        time.sleep(0.05)
    else:
        pytest.fail("no trial finished within 120 s")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {t.number: t for t in load_study(study).trials if t.state.name == "COMPLETE"}
    assert 1 <= len(before) < 3
    first_pid = next(iter(before.values())).user_attrs["pid"]

    out = subprocess.run(["bash", "-c", cmd], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    trials = load_study(study).trials
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    assert len(complete) == 3  # 3 finished trials in all: the ones before the kill were not run again
    for t in complete:
        if t.number in before:
            assert t.values == before[t.number].values and t.datetime_complete == before[t.number].datetime_complete
            assert t.user_attrs["pid"] == first_pid
        else:
            assert t.user_attrs["pid"] != first_pid
    failed = [t for t in trials if t.state.name == "FAIL"]
    space_keys = set(parse_space(yaml.safe_load(yaml.safe_load((study / "tune.yaml").read_text())["space_yaml"])))
    for t in failed:  # a trial the kill interrupted: its parameters were queued again and finished once
        if set(t.params) == space_keys:
            assert sum(c.params == t.params for c in complete) == 1
        else:  # killed while the sampler was still drawing its parameters: nothing had been evaluated
            assert not any(c.params == t.params for c in complete)
    assert len(trials) == 3 + len(failed)
    cfg = load_config(study / "best.yaml")
    best = min(complete, key=lambda t: t.value)
    assert cfg.locomotion.raibert_k == pytest.approx(best.params["locomotion.raibert_k"])
    assert cfg.locomotion.q_weights[5] == pytest.approx(best.params["locomotion.q_weights[5]"])
    report = json.loads((study / "report" / "report.json").read_text())
    assert [r["scenario"] for r in report["table"]] == ["tiny"]
    assert report["table"][0]["default"]["score"] > 0 and report["table"][0]["best"]["score"] > 0
    for f in ("report.md", "history.png", "trot.png"):
        assert (study / "report" / f).stat().st_size > 500
    # a different study in the same folder is refused, naming what differs
    again = subprocess.run(_t2e("tune", "--space", str(ROOT / "talk2escape/assets/tune/example_space.yaml"),
                                "--scenarios", "bench", "--trials", "3", "--study", str(study)),
                           env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "holds another study" in again.stderr and "scenarios" in again.stderr


def test_falling_region_is_pruned(tmp_path):
    # MPC normal forces capped at 5 N per foot cannot carry the robot: those trials fall and are pruned
    space = "params:\n  locomotion.fz_max: {choices: [5.0, 150.0]}\n"
    spec = StudySpec(space_yaml=space, scenarios=["tiny"], train_seeds=[0], heldout_seeds=[100], sampler="random",
                     seed=3)
    summary = run_study(tmp_path / "s", spec, RunConfig(), n_trials=4, progress=False)
    trials = load_study(tmp_path / "s").trials
    assert summary["finished"] == 4
    assert {t.params["locomotion.fz_max"] for t in trials} == {5.0, 150.0}
    for t in trials:
        if t.params["locomotion.fz_max"] == 5.0:
            assert t.state.name == "PRUNED" and t.user_attrs["fell_in"] == "tiny seed 0"
            assert t.intermediate_values and list(t.intermediate_values.values())[0] > 10.0  # the fall penalty
        else:
            assert t.state.name == "COMPLETE" and t.value < 1.0
    best = yaml.safe_load((tmp_path / "s" / "best.yaml").read_text())
    assert best["locomotion"]["fz_max"] == 150.0


def test_start_from_a_configuration_is_tried_right_after_the_baseline(tmp_path):
    space = "params:\n  locomotion.raibert_k: {low: 0.1, high: 0.2}\n  locomotion.q_weights[9]: {low: 3.0, high: 30.0}\n"
    start = RunConfig()
    start.locomotion.raibert_k = 0.123
    qw = list(start.locomotion.q_weights)
    qw[9] = 4.5
    start.locomotion.q_weights = tuple(qw)
    point = start_point(start, parse_space(yaml.safe_load(space)), "start.yaml")
    assert point == {"locomotion.raibert_k": 0.123, "locomotion.q_weights[9]": 4.5}
    spec = StudySpec(space_yaml=space, scenarios=["tiny"], train_seeds=[0], heldout_seeds=[100], sampler="random",
                     start_points=[point])
    base = RunConfig()
    base.locomotion.raibert_k = 0.15  # inside the space, so the base configuration is trial 0
    run_study(tmp_path / "s", spec, base, n_trials=3, progress=False)
    trials = sorted(load_study(tmp_path / "s").trials, key=lambda t: t.number)
    assert trials[0].user_attrs.get("baseline") and trials[0].params["locomotion.raibert_k"] == 0.15
    assert trials[1].user_attrs.get("start_point") == 0 and trials[1].params == point
    # a start point outside the space is refused, naming the parameter
    start.locomotion.raibert_k = 0.5
    with pytest.raises(TuneError, match=r"start.yaml: its locomotion.raibert_k lies outside"):
        start_point(start, parse_space(yaml.safe_load(space)), "start.yaml")


def test_worst_relative_objective_is_the_worst_scenario_against_the_base():
    from talk2escape.tuning.search import objective_values

    results = [{"scenario": "a", "score": 0.8}, {"scenario": "a", "score": 1.0}, {"scenario": "b", "score": 0.33}]
    # a: 0.9 / 1.0 = 0.9, b: 0.33 / 0.3 = 1.1 -> the loss in b counts, not the mean
    assert objective_values(results, False, {"a": 1.0, "b": 0.3}) == pytest.approx(1.1)
    assert objective_values(results, False) == pytest.approx(0.71)


def test_target_guarded_objective_is_the_target_plus_the_losses_elsewhere():
    from talk2escape.tuning.search import GUARD_PENALTY, objective_values

    results = [{"scenario": "a", "score": 0.8}, {"scenario": "a", "score": 1.0}, {"scenario": "b", "score": 0.33},
               {"scenario": "c", "score": 0.1}]
    base = {"a": 1.0, "b": 0.3, "c": 0.2}
    # target a: 0.9; b is 10 % worse than the base (+GUARD_PENALTY x 0.1); c's gain (0.5) earns nothing
    assert objective_values(results, False, base, "target_guarded", "a") == pytest.approx(0.9 + GUARD_PENALTY * 0.1)
    better = [{"scenario": "a", "score": 0.85}, {"scenario": "b", "score": 0.3}]
    assert objective_values(better, False, base, "target_guarded", "a") == pytest.approx(0.85)
    # with a 4 % slack b is charged for 10 - 4 = 6 % only
    assert objective_values(results, False, base, "target_guarded", "a", 0.04) == pytest.approx(0.9 + GUARD_PENALTY * 0.06)


def test_a_scenario_the_seed_does_not_change_runs_once_per_trial(monkeypatch):
    """corridor_door has no random part: its one run stands for every seed; goto (random targets) runs per seed."""
    import talk2escape.tuning.scenarios as scenarios
    from talk2escape.tuning.search import evaluate_config

    shipped = load_scenarios()
    assert not shipped.get("corridor_door").seeded and not shipped.get("bench").seeded
    assert shipped.get("goto").seeded and shipped.get("field_payload_1kg").seeded and shipped.get("push").seeded
    runs = []
    real = scenarios.run_scenario

    def counted(cfg, name, seed, scenario_set=None):
        runs.append((name, seed))
        return real(cfg, name, seed, scenario_set)

    monkeypatch.setattr(scenarios, "run_scenario", counted)
    results = evaluate_config(load_config(None), ["tiny"], [0, 1, 2], shipped)
    assert runs == [("tiny", 0)] and [r["seed"] for r in results] == [0, 1, 2]
    assert len({r["score"] for r in results}) == 1


def test_two_workers_share_one_study(tmp_path):
    space = "params:\n  locomotion.raibert_k: {low: 0.1, high: 0.2}\n"
    spec = StudySpec(space_yaml=space, scenarios=["tiny"], train_seeds=[0], heldout_seeds=[100], sampler="random")
    summary = run_study(tmp_path / "s", spec, RunConfig(), n_trials=4, workers=2, progress=False)
    trials = load_study(tmp_path / "s").trials
    assert 4 <= summary["finished"] <= 5  # a second worker may finish one more when both end together
    assert all(t.state.name == "COMPLETE" for t in trials)
    pids = {t.user_attrs["pid"] for t in trials}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2  # the trials ran in the worker processes
    assert len({t.params["locomotion.raibert_k"] for t in trials}) == len(trials)  # no trial evaluated twice
    assert summary["this_run"]["workers"] == 2 and summary["this_run"]["trials_per_hour"] > 0


MJX_SPACE = """params:
  locomotion.raibert_k: {low: 0.05, high: 0.3}
  locomotion.q_weights[5]: {low: 20.0, high: 150.0, log: true}
"""


def test_mjx_backend_refuses_what_the_jax_controller_lacks(tmp_path):
    pytest.importorskip("mujoco.mjx")
    space = tmp_path / "space.yaml"
    space.write_text("params:\n  tracker.max_vx: {low: 0.3, high: 0.8}\n")
    p = subprocess.run([sys.executable, "-m", "talk2escape.cli.main", "tune", "--backend", "mjx", "--space", str(space),
                        "--scenarios", "tiny", "--trials", "2", "--study", str(tmp_path / "st")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "tracker.max_vx" in p.stderr and "--backend cpu" in p.stderr
    assert "Traceback" not in p.stderr


def test_mjx_backend_scores_a_generation_in_one_rollout(tmp_path):
    """CPU JAX here (a GPU in use): 3 trials = one generation of 2 and one of 1 (padded), one seed each."""
    pytest.importorskip("mujoco.mjx")
    space = tmp_path / "space.yaml"
    space.write_text(MJX_SPACE)
    study = tmp_path / "st"
    spec = StudySpec(space_yaml=MJX_SPACE, scenarios=["tiny"], train_seeds=[0], heldout_seeds=[100],
                     sampler="cmaes", backend="mjx", population=2)
    summary = run_study(study, spec, RunConfig(), 3)
    assert summary["finished"] == 3 and summary["mjx"]["generations"] == 2
    assert summary["mjx"]["robots_per_rollout"] == 2
    st = load_study(study)
    trials = [t for t in st.trials if t.state.name == "COMPLETE"]
    assert len(trials) == 3 and all(t.user_attrs["backend"] == "mjx" for t in trials)
    assert trials[0].user_attrs.get("baseline")  # the defaults are trial 0, scored in the same rollout
    assert all(np.isfinite(t.value) and t.value > 0 for t in trials)
    best = load_config(study / "best.yaml")  # a run configuration
    assert best.locomotion.raibert_k == pytest.approx(summary["best"]["params"]["locomotion.raibert_k"])
    # the same study resumes: already finished, nothing runs again
    again = run_study(study, spec, RunConfig(), 3)
    assert again["this_run"]["trials_finished"] == 0 and "mjx" not in again
