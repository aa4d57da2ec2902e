"""Convex-MPC locomotion: MPC standing solution, leg Jacobians, estimator, closed-loop trot in MuJoCo."""

from __future__ import annotations

import ast
from pathlib import Path

import mujoco
import numpy as np
import pytest

from talk2escape.config import LocomotionConfig, RunConfig
from talk2escape.control.gait import GaitScheduler, swing_reference
from talk2escape.control.kinematics import GRAVITY, LegKinematics
from talk2escape.control.locomotion import LocomotionController
from talk2escape.control.mpc import ConvexMpc
from talk2escape.robot import go2

CONTROL_DIR = Path(__file__).resolve().parents[1] / "talk2escape" / "control"


@pytest.fixture(scope="module")
def kin() -> LegKinematics:
    return LegKinematics(payload_mass=LocomotionConfig().payload_mass)


def _sim(cfg: RunConfig | None = None, friction: float | None = None):
    from talk2escape.tuning.testbed import make_sim

    return make_sim(cfg or RunConfig(), friction)


def _run(sim, ctrl, seconds: float, on_tick=None) -> None:
    use_truth = ctrl.cfg.estimator == "ground_truth"
    for k in range(int(round(seconds / sim.dt))):
        if use_truth:
            ctrl.estimator.feed(sim.ground_truth())
        sim.write_command(ctrl.update(sim.read_state()))
        sim.step()
        if on_tick is not None:
            on_tick(k)


# ---- static pieces ---------------------------------------------------------------------------------
def test_control_never_imports_the_simulator():
    for path in CONTROL_DIR.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for n in names:
                assert not n.startswith("talk2escape.sim"), f"{path.name} imports {n}"
                assert n != "talk2escape.sim.robot", f"{path.name} imports {n}"
                assert n != "mujoco", f"{path.name} imports mujoco"


def test_standing_mpc_solution_carries_mg_over_four_in_the_cone(kin):
    cfg = LocomotionConfig()
    mass, com, inertia = kin.composite_inertia(go2.STAND_Q)
    mpc = ConvexMpc(mass, inertia, horizon=cfg.mpc_horizon, dt=cfg.mpc_dt, mu=cfg.mu, fz_max=cfg.fz_max,
                    q_weights=cfg.q_weights, r_weight=cfg.r_weight, eps=cfg.osqp_eps, max_iter=cfg.osqp_max_iter,
                    terminal_weight=cfg.terminal_weight)
    feet = kin.foot_positions(go2.STAND_Q)
    feet[:, 2] = -cfg.body_height + go2.FOOT_RADIUS  # feet on the ground, base at the reference height
    N = mpc.N
    x0 = np.zeros(12)
    x0[5] = cfg.body_height
    x_ref = np.tile(x0, (N, 1))
    r = np.tile(feet - com, (N, 1, 1))
    for _ in range(5):  # warm-started cycles, as in the controller
        sol = mpc.solve(x0, x_ref, r, np.ones((N, 4), bool))
    f = sol.first
    mg4 = mass * GRAVITY / 4
    assert sol.status.startswith("solved")
    np.testing.assert_allclose(f[:, 2], mg4, rtol=0.06)
    assert abs(f[:, 2].sum() - mass * GRAVITY) < 0.03 * mass * GRAVITY
    # every force inside the friction pyramid (and the cone it approximates from inside per axis)
    for k in range(N):
        fk = sol.forces[k]
        assert np.all(fk[:, 2] >= -1e-3) and np.all(fk[:, 2] <= cfg.fz_max + 1e-3)
        assert np.all(np.abs(fk[:, 0]) <= cfg.mu * fk[:, 2] + 1e-3)
        assert np.all(np.abs(fk[:, 1]) <= cfg.mu * fk[:, 2] + 1e-3)
    assert np.all(np.abs(f[:, :2]) < 0.05 * mg4)  # standing still: essentially vertical


def test_mpc_zero_force_on_swing_legs_and_cone(kin):
    mass, com, inertia = kin.composite_inertia(go2.STAND_Q)
    mpc = ConvexMpc(mass, inertia, mu=0.3)
    N = mpc.N
    feet = kin.foot_positions(go2.STAND_Q) - com
    x0 = np.zeros(12)
    x0[5], x0[9] = 0.28, 0.2
    x_ref = np.tile(x0, (N, 1))
    x_ref[:, 9] = 0.5
    sched = GaitScheduler(0.4, "trot").schedule(N, mpc.dt)
    sol = mpc.solve(x0, x_ref, np.tile(feet, (N, 1, 1)), sched)
    swing = ~sched
    assert np.abs(sol.forces[swing]).max() < 1e-3
    st = sol.forces[sched]
    assert np.all(np.hypot(st[:, 0], st[:, 1]) <= np.sqrt(2) * 0.3 * st[:, 2] + 1e-3)
    assert sol.forces[0, :, 0].sum() > 0.0  # accelerating forwards


def test_leg_jacobian_matches_finite_differences(kin):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = go2.STAND_Q + rng.uniform(-0.4, 0.4, 12)
        ls = kin.compute(q)
        eps = 1e-6
        for leg in range(4):
            J_fd = np.zeros((3, 3))
            for j in range(3):
                dq = np.zeros(12)
                dq[3 * leg + j] = eps
                J_fd[:, j] = (kin.foot_positions(q + dq)[leg] - kin.foot_positions(q - dq)[leg]) / (2 * eps)
            np.testing.assert_allclose(ls.jac[leg], J_fd, atol=1e-6)
        # a leg's Jacobian does not depend on the other legs' joints
        q2 = q.copy()
        q2[3:6] += 0.3
        np.testing.assert_allclose(kin.compute(q2).jac[0], ls.jac[0], atol=1e-12)


def test_pinocchio_model_matches_mujoco_feet_and_mass(kin):
    sim = _sim()
    m, d = sim.model, sim.data
    rng = np.random.default_rng(0)
    q = go2.STAND_Q + rng.uniform(-0.3, 0.3, 12)
    for i, name in enumerate(go2.JOINT_NAMES):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = q[i]
    mujoco.mj_forward(m, d)
    base = m.body("base").id
    Rb, pb = d.xmat[base].reshape(3, 3), d.xpos[base]
    ours = kin.foot_positions(q)
    for i, leg in enumerate(go2.UNITREE_LEGS):
        np.testing.assert_allclose(ours[i], Rb.T @ (d.site(f"{leg}_foot").xpos - pb), atol=1e-9)
    assert abs(kin.total_mass - m.body_subtreemass[base]) < 0.01


def test_swing_reference_ends_at_target_with_zero_velocity():
    start = np.array([[0.0, 0.0, 0.02], [0.1, 0.0, 0.02]])
    target = np.array([[0.1, 0.05, 0.02], [0.2, 0.0, 0.0]])
    p0, v0 = swing_reference(start, target, np.zeros(2), 0.2, 0.08)
    p1, v1 = swing_reference(start, target, np.ones(2), 0.2, 0.08)
    pm, _ = swing_reference(start, target, np.full(2, 0.5), 0.2, 0.08)
    np.testing.assert_allclose(p0, start, atol=1e-12)
    np.testing.assert_allclose(p1, target, atol=1e-12)
    np.testing.assert_allclose(v0, 0.0, atol=1e-12)
    np.testing.assert_allclose(v1, 0.0, atol=1e-12)
    np.testing.assert_allclose(pm[:, 2], np.maximum(start[:, 2], target[:, 2]) + 0.08)


# ---- closed loop in MuJoCo -------------------------------------------------------------------------
def test_estimator_tracks_ground_truth_velocity_during_a_trot():
    sim = _sim()
    ctrl = LocomotionController(RunConfig().locomotion)
    assert ctrl.cfg.estimator == "kalman"
    errs = []

    def record(k):
        if k * sim.dt > 0.5:
            errs.append(ctrl.estimate.vel - sim.ground_truth().lin_vel_world)

    _run(sim, ctrl, 0.3)
    ctrl.set_command(0.4, 0.0, 0.3)
    _run(sim, ctrl, 3.0, record)
    assert ctrl.gait.name == "trot"
    errs = np.array(errs)
    assert np.abs(errs[:, :2]).max() < 0.1, np.abs(errs).max(axis=0)
    assert np.sqrt(np.mean(errs ** 2, axis=0)).max() < 0.05


def test_closed_loop_trot_moves_forward_without_falling():
    sim = _sim()
    ctrl = LocomotionController(RunConfig().locomotion)
    x0 = sim.ground_truth().pos.copy()
    worst = {"z": 1.0, "tilt": 0.0}

    def watch(_k):
        gt = sim.ground_truth()
        worst["z"] = min(worst["z"], float(gt.pos[2]))
        worst["tilt"] = max(worst["tilt"], float(np.abs(gt.rpy[:2]).max()))

    ctrl.set_command(0.4, 0.0, 0.0)
    _run(sim, ctrl, 3.0, watch)
    dx = sim.ground_truth().pos - x0
    assert 1.0 <= dx[0] <= 1.4, dx
    assert abs(dx[1]) < 0.15
    assert worst["z"] > 0.2 and worst["tilt"] < 0.3, worst
    assert ctrl.mode == "balance"
    assert np.all(np.abs(ctrl.tau) <= go2.TORQUE_LIMITS + 1e-9)


def test_stands_up_from_lying_then_balances():
    cfg = RunConfig()
    cfg.robot.start = "lying"
    from talk2escape.sim.robot import SimGo2
    from talk2escape.sim.worlds import EmptyWorld

    sim = SimGo2(cfg, world=EmptyWorld())
    ctrl = LocomotionController(cfg.locomotion)
    _run(sim, ctrl, 0.2)
    assert ctrl.mode == "passive"
    assert sim.ground_truth().pos[2] < 0.12
    ctrl.stand_up()
    _run(sim, ctrl, 2.5)
    assert ctrl.mode == "balance"
    gt = sim.ground_truth()
    assert abs(gt.pos[2] - cfg.locomotion.body_height) < 0.03
    assert np.abs(gt.rpy[:2]).max() < 0.05


def test_bench_short_profile_reports_fields_and_effective_low_friction():
    from talk2escape.tuning.testbed import run_locomotion_bench

    profile = (("stand", 0.5, (0.0, 0.0, 0.0)), ("forward", 2.0, (0.5, 0.0, 0.0)), ("stop", 1.0, (0.0, 0.0, 0.0)))
    r = run_locomotion_bench(RunConfig(), push=True, friction=0.35, profile=profile)
    for key in ("real_time_factor", "mpc_ms_p50", "mpc_ms_p99", "vx_rmse", "vy_rmse", "wz_rmse", "falls",
                "max_abs_roll", "max_abs_pitch", "estimator", "pushes", "friction"):
        assert key in r
    assert r["estimator"] == "kalman" and r["falls"] == 0
    assert r["friction"]["contact_measured"] == [0.35, 0.35]  # the foot-floor contacts really use 0.35
    assert r["pushes"]["count"] == 1 and r["pushes"]["list"][0]["t"] == 3.0  # 30 N for 0.2 s at 3 s
    assert abs(np.linalg.norm(r["pushes"]["list"][0]["force_world_N"]) - 30.0) < 0.1
    assert r["vx_rmse"] < 0.15 and r["mpc_solves"] > 0


# ---- slip-aware locomotion -----------------------------------------------------------------------
def test_mpc_per_foot_friction_updates_in_place(kin):
    mass, com, inertia = kin.composite_inertia(go2.STAND_Q)
    mpc = ConvexMpc(mass, inertia, mu=0.4, eps=1e-5, max_iter=4000)
    solver = mpc.solver
    N = mpc.N
    feet = kin.foot_positions(go2.STAND_Q) - com
    x0 = np.zeros(12)
    x0[5] = 0.28
    x_ref = np.tile(x0, (N, 1))
    x_ref[:, 9] = 1.0  # ask for a hard forward acceleration: the friction bound binds
    mu = np.array([0.1, 0.4, 0.4, 0.1])
    for _ in range(3):
        sol = mpc.solve(x0, x_ref, np.tile(feet, (N, 1, 1)), np.ones((N, 4), bool), mu=mu)
    assert mpc.solver is solver  # no re-setup
    f = sol.forces
    assert np.all(np.abs(f[:, :, 0]) <= mu[None, :] * f[:, :, 2] + 0.05)
    assert np.abs(f[:, 0, 0]).max() < np.abs(f[:, 1, 0]).max()  # the slippery foot pushes less
    with pytest.raises(ValueError, match="mu"):
        mpc.solve(x0, x_ref, np.tile(feet, (N, 1, 1)), np.ones((N, 4), bool), mu=[0.4, 0.0, 0.4, 0.4])


def test_trot_across_a_slippery_patch_with_a_turn_detects_the_slip_there_and_stays_up():
    """mu 0.25 patch (the field preset's) under a forward stretch and an in-place turn; the MPC assumes 0.4.
    Without the detector this run falls (measured while writing the test); with it: no fall, the slip
    flag is raised only while a foot is over the patch, and it clears again."""
    from talk2escape.tuning.testbed import feet_over_patches, make_sim

    cfg = RunConfig()
    sim = make_sim(cfg, slip_patches=True, patch_centres=((1.3, 0.0),))
    ctrl = LocomotionController(cfg.locomotion, dt=sim.dt)
    log = []

    def watch(_k):
        gt = sim.ground_truth()
        log.append((sim.time, bool(feet_over_patches(sim).any()), bool(ctrl.slip.feet.any()), ctrl.slipping,
                    float(gt.pos[2]), float(np.abs(gt.rpy[:2]).max())))

    for seconds, cmd in ((0.5, (0, 0, 0)), (3.0, (0.5, 0, 0)), (2.0, (0, 0, 1.0)), (3.5, (0.4, 0, 0))):
        ctrl.set_command(*cmd)
        _run(sim, ctrl, seconds, watch)
    t, over, raw, flag, z, tilt = (np.array(c) for c in zip(*log))
    assert z.min() > 0.15 and tilt.max() < 0.8, (z.min(), tilt.max())  # no fall (ground truth)
    assert ctrl.mode == "balance"
    assert raw.sum() > 0 and np.all(over[raw])  # slips detected, each one with a foot on the patch
    assert not flag[t < t[over][0]].any()  # never before the patch
    assert flag.any() and not flag[-1]  # raised on the stretch, cleared after it
    assert ctrl.slip.mu_feet.min() > cfg.locomotion.slip_mu  # friction recovering toward nominal


def test_no_slip_detected_on_a_grippy_floor():
    sim = _sim()
    ctrl = LocomotionController(RunConfig().locomotion)
    raised = []
    for cmd in ((0.5, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.3, 0.0)):
        ctrl.set_command(*cmd)
        _run(sim, ctrl, 1.5, lambda _k: raised.append(ctrl.slipping))
    assert not any(raised) and ctrl.slip.events == 0


# ---- fall recovery -----------------------------------------------------------------------------
def test_a_forced_fall_is_standing_again_within_5_s():
    """A 333 N push for 0.2 s (seeded trial 6 of the fall-recovery bench) throws the trotting robot onto its
    back; the recovery stand rolls it over, folds the legs and stands it up, and it balances again."""
    from talk2escape.bench.fall_recovery import run_trial

    cfg = RunConfig()
    r = run_trial(cfg, seed=0, trial=6)
    assert r["fell"] and r["controller_falls"] >= 1  # ground truth: it really went down
    assert r["recovered"] and r["controller_recoveries"] >= 1 and r["final_mode"] == "balance"
    assert r["time_to_stand_s"] < 5.0, r
    assert any(p.startswith("roll") for p in r["phases"]) and r["phases"][-1] == "fold"


def test_recovery_is_off_unless_asked_for():
    """With fall_recovery unset (what `t2e deploy` gets without --auto-recover) a fall stays a fall."""
    cfg = RunConfig()
    assert cfg.locomotion.fall_recovery is None
    sim = _sim(cfg)
    ctrl = LocomotionController(cfg.locomotion)
    assert not ctrl.fall_recovery
    ctrl.set_command(0.3, 0.0, 0.0)
    _run(sim, ctrl, 0.5)
    sim.apply_perturbation(np.array([0.0, -400.0, 0.0]))
    _run(sim, ctrl, 0.2)
    sim.apply_perturbation(np.zeros(3))
    _run(sim, ctrl, 4.0)
    assert ctrl.mode == "fallen" and ctrl.falls == 1 and ctrl.recoveries == 0
    cmd = ctrl.update(sim.read_state())
    assert np.all(cmd.kp == 0.0) and np.all(cmd.tau == 0.0)  # damping only
    ctrl.recover()  # asked for explicitly (the sport API's RecoveryStand): it gets up after all
    _run(sim, ctrl, 10.0)
    assert ctrl.mode == "balance" and ctrl.recoveries == 1
    assert sim.ground_truth().pos[2] > 0.22
