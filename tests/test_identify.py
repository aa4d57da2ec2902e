"""Identification and validation on logs of a simulated robot whose reality the fit never sees."""

import json
import subprocess
import sys

import numpy as np
import pytest

from talk2escape.config import RunConfig
from talk2escape.validation.excitation import check_plan, plan_floor, plan_hanging, plan_walk

TRUTH = {"motor_strength": 0.9, "payload_mass_kg": 1.0, "command_latency_s": 0.006, "joint_damping": 0.35}


def _cfg(robot=None):
    cfg = RunConfig()
    return cfg.model_copy(update={"world": cfg.world.model_copy(update={"name": "empty"}),
                                  "robot": cfg.robot.model_copy(update=robot or {})})


@pytest.fixture(scope="module")
def reality_log():
    """30 s of the floor plan on a simulated Go2 that is weaker, heavier, later and more damped than nominal."""
    from talk2escape.validation.collect import collect_in_process

    return collect_in_process(_cfg(TRUTH), plan_floor(30.0))


def test_plans_stay_inside_their_safety_bounds():
    rng = np.random.default_rng(0)
    for plan in (plan_floor(60.0), plan_hanging(30.0), plan_walk(12.0)):
        report = check_plan(plan)
        assert report["max_speed"] < 4.0 and report["max_tick_torque"] < 0.5
        assert plan.command(0.0).kp.shape == (12,)
        # the check reads all ticks at once: the same targets as the tick-by-tick commands
        ts = np.concatenate([rng.uniform(0.0, plan.duration_s, 200), [s.t0 for s in plan.segments], [plan.duration_s]])
        assert np.allclose(plan.q_targets(ts), np.stack([plan.q_target(t) for t in ts]), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="too short"):
        plan_floor(10.0)


def test_the_walking_staircase_walks_under_the_locomotion_controller_and_replays():
    from talk2escape.validation.collect import collect_in_process
    from talk2escape.validation.replay import Replay, open_loop_errors

    plan = plan_walk(12.0)
    check_plan(plan)
    log = collect_in_process(_cfg({"motor_strength": 0.9}), plan)
    assert abs(log.duration_s - 12.0) < 0.1
    fwd = np.array([plan.velocity(t - log.t[0]) is not None and plan.velocity(t - log.t[0])[0] > 0.3 for t in log.t])
    assert log.base_vel[fwd, 0].mean() > 0.25  # it walked forward at the staircase's 0.4 m/s step
    contacts = log.foot_force > 8.0
    assert (contacts.sum(axis=1) == 2).mean() > 0.3  # trotting: two feet down much of the time
    rep = Replay(log, RunConfig())
    truth, nominal = open_loop_errors(rep, rep.run({"motor_strength": 0.9})), open_loop_errors(rep, rep.run({}))
    assert truth["joint_pos_rmse_rad_all"] < 0.5 * nominal["joint_pos_rmse_rad_all"]


def test_the_replay_honours_the_feet_friction():
    from talk2escape.validation.collect import collect_in_process
    from talk2escape.validation.replay import Replay

    log = collect_in_process(_cfg({"foot_friction": 0.5}), plan_floor(12.0, legs=("FR",)))
    rep = Replay(log, RunConfig())
    r_truth, r_nominal = rep.residual(rep.run({"foot_friction": 0.5})), rep.residual(rep.run({}))
    assert r_truth @ r_truth < 0.5 * (r_nominal @ r_nominal)


def test_the_log_holds_only_what_the_robot_reports(reality_log):
    log = reality_log
    assert abs(log.duration_s - 30.0) < 0.1
    assert len(log.cmd_t) >= len(log.t) - 1
    names = set(log.__dict__)
    assert not any(k in names for k in TRUTH)  # nothing of the reality is in the log


def test_replay_under_the_truth_predicts_the_log_and_the_nominal_model_does_not(reality_log):
    from talk2escape.validation.replay import Replay, open_loop_errors

    rep = Replay(reality_log, RunConfig())
    nominal = open_loop_errors(rep, rep.run({}))
    truth = open_loop_errors(rep, rep.run(TRUTH))
    assert truth["joint_pos_rmse_rad_all"] < 0.2 * nominal["joint_pos_rmse_rad_all"]
    assert truth["contact_agreement"] > 0.98


def test_refined_starts_leave_the_truth_almost_no_misfit_and_only_under_the_right_robot(reality_log):
    """The stance-foot inference of a window's start (base height and velocity) is what the replay misses under
    the truth; fitting the start to the window's first 50 ms removes most of it, when done under the right robot."""
    from talk2escape.validation.replay import Replay, ReplayConfig

    def misfit(rep):
        r = rep.residual(rep.run(TRUTH))
        return float(r @ r / r.size)

    aligned = ReplayConfig(align_commands=True)
    inferred = misfit(Replay(reality_log, RunConfig(), config=ReplayConfig(align_commands=True, refine_start_s=0.0)))
    under_truth = misfit(Replay(reality_log, RunConfig(), config=aligned, start_params=TRUTH))
    under_nominal = misfit(Replay(reality_log, RunConfig(), config=aligned))
    assert under_truth < 0.1 * inferred
    assert under_nominal > 3 * under_truth  # why the fit refines under its first pass's robot, not the nominal


def test_the_replay_models_the_actuator_lag_and_the_fit_space_reads_it_in_seconds():
    """A motor whose torque lags by a millisecond replays with the lag and misfits without it; the fit moves the
    lag's weight (the share of the last tick's torque left), which has a slope at zero lag where the lag has none."""
    from talk2escape.validation.collect import collect_in_process
    from talk2escape.validation.identify import lag_of_weight, lag_weight, load_space, overrides_of, parameter_space
    from talk2escape.validation.replay import Replay, ReplayConfig

    lagged = {"actuator_lag_s": 0.001}
    log = collect_in_process(_cfg(lagged), plan_floor(12.0, legs=("FR",)))
    rep = Replay(log, RunConfig(), config=ReplayConfig(align_commands=True), start_params=lagged)

    def misfit(params):
        r = rep.residual(rep.run(params))
        return float(r @ r / r.size)

    assert misfit(lagged) < 0.5 * misfit({})
    assert abs(float(lag_of_weight(lag_weight(0.00067))) - 0.00067) < 1e-12 and float(lag_weight(0.0)) == 0.0
    pd = parameter_space(RunConfig(), {"actuator_lag_s": load_space(None)["actuator_lag_s"]})
    assert overrides_of(pd, [float(lag_weight(0.001))]) == {"actuator_lag_s": pytest.approx(0.001)}


def test_commands_are_aligned_from_the_motor_boards_torque_reports(reality_log):
    """The tick each command took effect, read from tau_est, survives a link that delivers some commands late."""
    from dataclasses import replace

    from talk2escape.validation.replay import align_commands, command_index

    a = align_commands(reality_log)
    assert a.delay_ticks == 3 and a.delay_share > 0.99  # 6 ms at 500 Hz
    # 5 % of the commands look a tick later on the deploy side's clock than the robot applied them: a constant
    # latency then names the wrong command at those ticks, the alignment still names the applied one
    late = np.random.default_rng(0).random(len(reality_log.cmd_t)) < 0.05
    jittered = replace(reality_log, cmd_t=reality_log.cmd_t + np.where(late, 0.002, 0.0))
    b = align_commands(jittered)
    assert b.delay_ticks == 3
    distinct = np.abs(np.diff(reality_log.cmd_q, axis=0)).max(axis=1) > 1e-6  # ticks where the choice matters
    telling = np.concatenate([[False], distinct])[a.applied]
    assert (b.applied[telling] == a.applied[telling]).mean() > 0.99
    constant = np.clip(command_index(jittered) - 3, 0, None)
    assert (constant[telling] != a.applied[telling]).mean() > 0.02


def test_commands_stamped_after_the_tick_they_took_effect_are_still_aligned(reality_log):
    """The deploy side stamps a command with its own clock, which can read later than the robot's tick (a state's
    transport delay, a lockstep simulator that waits for a slow controller): at zero latency such a command looks
    applied before it was sent, and the alignment must still name it."""
    from dataclasses import replace

    from talk2escape.validation.replay import align_commands

    a = align_commands(reality_log)
    # every stamp 6 ms late makes the 6 ms latency read as none; 40 % a tick later still, 10 % two ticks
    rng = np.random.default_rng(1)
    extra = np.where(rng.random(len(reality_log.cmd_t)) < 0.4, 0.002, 0.0)
    extra += np.where(rng.random(len(reality_log.cmd_t)) < 0.1, 0.002, 0.0)
    stamps = np.maximum.accumulate(reality_log.cmd_t + 0.006 + extra)  # a clock that never runs back
    stamped_late = replace(reality_log, cmd_t=stamps)
    b = align_commands(stamped_late)
    assert b.delay_ticks == 0 and b.matched_share > 0.99
    # the torque law of the command named at each tick is the one the robot applied (where two commands give
    # torques within the reports' resolution, either is right)
    log = reality_log

    def torque(j):
        k = np.arange(len(j))
        return log.cmd_kp[j] * (log.cmd_q[j] - log.q[k]) + log.cmd_kd[j] * (log.cmd_dq[j] - log.dq[k]) + log.cmd_tau[j]

    assert (np.abs(torque(b.applied) - torque(a.applied)).max(axis=1) < 0.01).mean() > 0.995


def test_the_windows_on_a_batch_are_each_window_stepped_alone(reality_log):
    """The replay runs every window, and every parameter point of a Jacobian, as simulations of one
    ``mujoco.batch``: a window stepped alone on an MjData under the motor boards' law gives the same numbers bit for
    bit, and so do one thread and two, and a batch of points and each point on its own."""
    import mujoco

    from talk2escape.sim.robot import motor_torques
    from talk2escape.validation.identify import ResidualFn, parameter_space
    from talk2escape.validation.replay import Replay, ReplayConfig

    config = ReplayConfig(align_commands=True, refine_start_s=0.0)
    rep = Replay(reality_log, RunConfig(), config=config)
    sim = rep.run(TRUTH)
    (m,), _, _ = rep._point_models([TRUTH])
    d = mujoco.MjData(m)
    w = 1
    (qpos0, qvel0), s, n = rep._starts[w], int(rep.windows.start[w]), int(rep.windows.n[w])
    mujoco.mj_resetData(m, d)
    d.qpos[:], d.qvel[:] = qpos0, qvel0
    d.ctrl[rep._servo_act] = qpos0[rep._servo_qadr]
    cq, cdq, ckp, ckd, ctau = rep._commands(0.0)
    alone = []
    for k in range(s, s + n):
        if rep._servo_at is not None:
            d.ctrl[rep._servo_act] = rep._servo_at[min(k + 1, len(reality_log.t) - 1)]
        motor_torques(cq[k], cdq[k], ckp[k], ckd[k], ctau[k], d.qpos, d.qvel, rep._qadr, rep._vadr, rep._act,
                      rep._limits, d.ctrl)
        mujoco.mj_step(m, d)
        alone.append(np.concatenate([d.qpos[rep._qadr], d.sensordata[rep._touch]]))
    first = int(rep.windows.n[:w].sum())
    batched = np.concatenate([sim["q"], sim["foot_force"]], axis=1)[first:first + n]
    assert np.array_equal(np.array(alone), batched)

    one, two = (ResidualFn([reality_log], RunConfig(), config, [np.zeros(3)], workers=t) for t in (1, 2))
    points = ({}, TRUTH)
    each = [one.evaluate(p) for p in points]
    assert all(np.array_equal(a, two.evaluate(p)) for a, p in zip(each, points))
    pd = parameter_space(RunConfig(), {"motor_strength": dict(min=0.5, max=1.5), "joint_damping": dict(min=0.0, max=2.0)})
    X = np.stack([pd.as_vector(), pd.as_vector() * 0.95], axis=1)
    cols = two(X, pd)[0][0]
    assert cols.shape[1] == 2 and all(np.array_equal(cols[:, i], one(X[:, i], pd)[0][0]) for i in range(2))
    # points of different latencies (the simulator's own prediction, commands not aligned) and lags on one batch
    plain = Replay(reality_log, RunConfig(), config=ReplayConfig(refine_start_s=0.0))
    points = [{"command_latency_s": 0.0041}, {"command_latency_s": 0.006, "actuator_lag_s": 0.0005}, {}]
    for together, p in zip(plain.run_many(points), points):
        alone = plain.run(p)
        assert all(np.array_equal(together[k], alone[k]) for k in alone)


def test_fit_recovers_strength_payload_latency_and_damping(reality_log, tmp_path):
    from talk2escape.validation.identify import fit, write_fit_outputs

    space = {"motor_strength": dict(min=0.5, max=1.5, per_motor=False), "joint_damping": dict(min=0.0, max=2.0),
             "payload_mass_kg": dict(min=0.0, max=5.0), "command_latency_s": dict(min=0.0, max=0.04)}
    # five iterations a pass: on this log the first pass's cost stops falling after four, and 5 or 15 a pass give
    # the same estimates to six digits; the last pass on every second window: half the time, the same estimates
    # to 1e-3 of their truth
    from talk2escape.validation.replay import ReplayConfig

    result = fit([reality_log], RunConfig(), space, ReplayConfig(align_commands=True, window_stride=2), workers=2,
                 max_iters=5)
    p = result.params
    assert abs(p["motor_strength"]["value"] / 0.9 - 1) < 0.05
    assert abs(p["payload_mass_kg"]["value"] - 1.0) < 0.3
    assert abs(p["command_latency_s"]["value"] - 0.006) < 0.002
    assert abs(p["joint_damping"]["value"] / 0.35 - 1) < 0.3
    assert result.residual_after < 0.1 * result.residual_before
    for name, entry in p.items():
        assert np.all(np.asarray(entry["ci_low"]) <= np.asarray(entry["value"]))
        assert np.all(np.asarray(entry["value"]) <= np.asarray(entry["ci_high"])), name
    paths = write_fit_outputs(result, [reality_log], RunConfig(), tmp_path)
    est = json.loads(paths["estimates"].read_text())
    assert set(est) >= {"params", "residual_before", "residual_after", "fit_wall_s"} and est["window_stride"] == 2
    assert set(est["params"]["payload_mass_kg"]) == {"value", "ci_low", "ci_high", "nominal"}
    from talk2escape.config import load_config

    calibrated = load_config(paths["calibrated"])  # every command takes it with -c
    assert abs(calibrated.robot.payload_mass_kg - p["payload_mass_kg"]["value"]) < 1e-6
    assert "<img" in paths["report"].read_text()


def test_sysid_fit_refuses_a_folder_without_a_log(tmp_path):
    out = subprocess.run([sys.executable, "-m", "talk2escape.cli.main", "sysid", "fit", str(tmp_path), "--out",
                          str(tmp_path / "fit")], capture_output=True, text=True)
    assert out.returncode == 2
    assert "log.mcap" in out.stderr and "Traceback" not in out.stderr


def test_a_bad_parameter_space_names_the_parameter(tmp_path):
    from talk2escape.validation.identify import SpaceError, load_space

    bad = tmp_path / "space.yaml"
    bad.write_text("payload_mass: {min: 0, max: 3}\n")
    with pytest.raises(SpaceError, match="payload_mass"):
        load_space(bad)
    bad.write_text("payload_mass_kg: {min: 3, max: 1}\n")
    with pytest.raises(SpaceError, match="payload_mass_kg"):
        load_space(bad)


def test_cluster_intervals_hold_for_parameters_of_very_different_units():
    """A column a million times another's (an armature beside a mass): both intervals finite, nonzero, and equal
    to the ordinary least-squares ones when every sample is its own cluster."""
    from talk2escape.validation.identify import cluster_intervals

    rng = np.random.default_rng(1)
    n = 4000
    J = np.column_stack([rng.normal(size=n) * 1e4, rng.normal(size=n) * 1e-4, rng.normal(size=n)])
    r = rng.normal(size=n) * 0.1
    half = cluster_intervals(r, J, np.arange(n))
    ols = 1.96 * np.sqrt(np.diag(np.linalg.inv(J.T @ J)) * (r @ r) / n)
    assert np.all(np.isfinite(half)) and np.all(half > 0)
    np.testing.assert_allclose(half, ols, rtol=0.1)


def test_the_floor_plan_sweeps_the_payload_servo_and_the_replay_turns_it_as_logged():
    """The sway sweeps the payload's servo (its own link, logged as /lowlevel/servo); a replay that turns the
    simulated servo as the log has it predicts the sway better than one that holds it still."""
    import dataclasses

    from talk2escape.validation.collect import collect_in_process
    from talk2escape.validation.replay import Replay, ReplayConfig

    plan = plan_floor(20.0, legs=("FR",))
    bounds = check_plan(plan)
    assert plan.sweeps_servo and bounds["servo_range_rad"][1] > 2.0 and bounds["servo_max_speed"] < 4.0
    assert not plan_floor(20.0, legs=("FR",), servo_sweep=False).sweeps_servo
    log = collect_in_process(_cfg(), plan)
    sway = next(s for s in plan.segments if s.name == "sway")
    t = log.servo_t - log.t[0]
    assert len(log.servo_t) > 0.9 * plan.duration_s * 100  # 100 Hz
    inside = (t >= sway.t0) & (t < sway.t1)
    assert np.ptp(log.servo_angle[inside]) > 1.5 and np.abs(log.servo_angle[t < sway.t0]).max() < 0.05
    held = dataclasses.replace(log, servo_t=np.zeros(0), servo_angle=np.zeros(0))
    cfg = ReplayConfig(align_commands=True)

    def sway_misfit(the_log):
        rep = Replay(the_log, RunConfig(), config=cfg)
        r = rep.residual(rep.run({})).reshape(len(rep.windows.start), -1)
        in_sway = (the_log.t[rep.windows.start] - the_log.t[0]) > sway.t0
        return float((r[in_sway] ** 2).mean())

    assert sway_misfit(log) < 0.5 * sway_misfit(held)
