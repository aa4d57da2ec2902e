"""The MJX backend on CPU JAX: scene, kinematics, the batched QP solver, and CPU-vs-JAX equivalence."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from talk2escape.config import LocomotionConfig, RunConfig
from talk2escape.control.jax_locomotion import leg_gravity, leg_kinematics
from talk2escape.control.jax_mpc import MpcProblem, MpcWeights, condensed_qp, solve_mpc
from talk2escape.control.kinematics import LegKinematics
from talk2escape.control.mpc import ConvexMpc
from talk2escape.robot import go2
from talk2escape.sim.mjx_scene import build_mjx_model
from talk2escape.sim.scene import build_scene
from talk2escape.sim.worlds import EmptyWorld


def test_mjx_scene_is_the_cpu_model_with_feet_only_collisions():
    cfg = RunConfig()
    model = build_mjx_model(cfg)
    cpu = build_scene(cfg, world=EmptyWorld()).model
    assert model.nq == cpu.nq and model.nu == cpu.nu
    assert mujoco.mj_getTotalmass(model) == pytest.approx(mujoco.mj_getTotalmass(cpu), abs=1e-9)
    assert np.allclose(model.body_inertia, cpu.body_inertia) and np.allclose(model.dof_frictionloss, cpu.dof_frictionloss)
    colliding = {model.geom(i).name for i in range(model.ngeom) if model.geom_contype[i] or model.geom_conaffinity[i]}
    assert colliding == {"floor", *go2.UNITREE_LEGS}
    assert model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL and model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    data = mjx.make_data(mjx.put_model(model))  # the full model fails here: (CYLINDER, BOX) not implemented
    assert data._impl.contact.geom.shape[0] == 4  # one contact per foot, no foot-foot pairs


def test_jax_leg_kinematics_and_gravity_match_pinocchio():
    kin = LegKinematics(0.166)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = go2.STAND_Q + rng.normal(0.0, 0.3, 12)
        dq = rng.normal(0.0, 2.0, 12)
        g = rng.normal(0.0, 1.0, 3)
        g *= 9.81 / np.linalg.norm(g)
        ref = kin.compute(q, dq)
        pos, vel, jac = leg_kinematics(jnp.asarray(q, jnp.float32), jnp.asarray(dq, jnp.float32))
        assert np.abs(np.asarray(pos) - ref.foot_pos).max() < 1e-5
        assert np.abs(np.asarray(vel) - ref.foot_vel).max() < 1e-4
        assert np.abs(np.asarray(jac) - ref.jac).max() < 1e-5
        tau = leg_gravity(jnp.asarray(q, jnp.float32), jnp.asarray(g, jnp.float32))
        assert np.abs(np.asarray(tau) - kin.leg_gravity(q, g)).max() < 1e-4


def _trot_problems(n: int, seed: int = 0):
    """MPC problems like the trot's: standing height, forward/turn references, trot schedules."""
    rng = np.random.default_rng(seed)
    cfg = LocomotionConfig()
    N, h = cfg.mpc_horizon, cfg.mpc_dt
    feet = np.array([[0.19, -0.14, -0.27], [0.19, 0.14, -0.27], [-0.19, -0.14, -0.27], [-0.19, 0.14, -0.27]])
    out = []
    for _ in range(n):
        v = rng.uniform(-0.3, 0.6)
        wz = rng.uniform(-0.8, 0.8)
        yaw = rng.uniform(-np.pi, np.pi)
        x0 = np.zeros(12)
        x0[0:2] = rng.normal(0, 0.02, 2)
        x0[2] = yaw
        x0[5] = 0.28 + rng.normal(0, 0.005)
        x0[9:11] = [np.cos(yaw) * v, np.sin(yaw) * v]
        x0[9:12] += rng.normal(0, 0.05, 3)
        k = np.arange(1, N + 1)
        x_ref = np.zeros((N, 12))
        x_ref[:, 2] = yaw + wz * h * k
        x_ref[:, 3] = np.cos(yaw) * v * h * k
        x_ref[:, 4] = np.sin(yaw) * v * h * k
        x_ref[:, 5] = cfg.body_height
        x_ref[:, 8] = wz
        x_ref[:, 9], x_ref[:, 10] = np.cos(yaw) * v, np.sin(yaw) * v
        phase = rng.uniform()
        lp = (phase + np.arange(N)[:, None] * h / cfg.gait_period + np.array([0, 0.5, 0.5, 0])) % 1.0
        contact = lp < 0.5
        r = np.tile(feet, (N, 1, 1)) + rng.normal(0, 0.02, (N, 4, 3))
        out.append((x0, x_ref, r, contact, rng.normal(0, 0.3, 3)))
    return cfg, out


def _weights_and_batch(cfg, mass, inertia, problems):
    """The MPC's weights (float32) and the problems as one batched MpcProblem."""
    f32 = jnp.float32
    w = MpcWeights(mass=f32(mass), inertia_body=jnp.asarray(inertia, f32), dt=f32(cfg.mpc_dt), mu=f32(cfg.mu),
                   fz_max=f32(cfg.fz_max), q_weights=jnp.asarray(cfg.q_weights, f32), r_weight=f32(cfg.r_weight),
                   terminal_weight=f32(cfg.terminal_weight))
    stack = [np.stack([p[i] for p in problems]) for i in range(5)]
    batch = MpcProblem(*(jnp.asarray(a, f32) if a.dtype != bool else jnp.asarray(a) for a in stack),
                       shift=jnp.zeros(len(problems), bool))
    return w, batch


@pytest.mark.parametrize("kkt", ["inverse", "riccati"])
def test_batched_admm_matches_osqp_on_the_mpc_qp(kkt):
    """The dense condensed QP is the sparse one; the fixed-iteration ADMM lands near OSQP's optimum, with the
    KKT systems solved by the explicit inverse or by the Riccati recursion."""
    cfg, problems = _trot_problems(24)
    mass, _, inertia = LegKinematics(cfg.payload_mass).composite_inertia(go2.STAND_Q)
    tight = ConvexMpc(mass, inertia, horizon=cfg.mpc_horizon, dt=cfg.mpc_dt, mu=cfg.mu, fz_max=cfg.fz_max,
                      q_weights=cfg.q_weights, r_weight=cfg.r_weight, max_iter=20000, eps=1e-8,
                      terminal_weight=cfg.terminal_weight)
    f32 = jnp.float32
    w, batch = _weights_and_batch(cfg, mass, inertia, problems)
    forces, sol = jax.jit(jax.vmap(lambda pb: solve_mpc(w, pb, jnp.zeros(120, f32), jnp.zeros(200, f32),
                                                        jnp.asarray(False), iterations=40, rho=0.001,
                                                        kkt=kkt)))(batch)
    forces = np.asarray(forces, float)
    for i, (x0, x_ref, r, contact, ab) in enumerate(problems):
        ref = tight.solve(x0, x_ref, r, contact, accel_bias=ab).forces
        # the first step's net force and moment (what moves the trunk) agree closely
        net, net_ref = forces[i, 0].sum(0), ref[0].sum(0)
        mom, mom_ref = np.cross(r[0], forces[i, 0]).sum(0), np.cross(r[0], ref[0]).sum(0)
        assert np.abs(net - net_ref).max() < 2.0, (i, net, net_ref)
        assert np.abs(mom - mom_ref).max() < 0.1, (i, mom, mom_ref)
        # and the objective is within 1e-5 (relative) of OSQP's
        pb = MpcProblem(*(jnp.asarray(a, f32) if a.dtype != bool else jnp.asarray(a) for a in (x0, x_ref, r, contact, ab)),
                        shift=jnp.asarray(False))
        P, q, *_ = condensed_qp(w, pb)
        P, q = np.asarray(P, float), np.asarray(q, float)
        cost = lambda x: 0.5 * x @ P @ x + q @ x  # noqa: E731
        c_admm, c_ref = cost(forces[i].ravel()), cost(ref.ravel())
        assert c_admm - c_ref <= 1e-5 * abs(c_ref), (i, c_admm, c_ref)
        # the friction pyramid and the swing feet hold (to solver tolerance)
        f = forces[i]
        assert np.all(np.abs(f[..., 0]) <= cfg.mu * f[..., 2] + 0.5) and np.all(np.abs(f[..., 1]) <= cfg.mu * f[..., 2] + 0.5)
        assert np.all(np.abs(f[~contact]) < 0.5) and np.all(f[..., 2] > -0.5)


def test_riccati_kkt_solves_give_the_inverse_iterates():
    """The Riccati recursion solves the condensed KKT system the explicit inverse solves: after 40 ADMM
    iterations from the same warm start the two runs' forces and multipliers agree to float32 rounding."""
    cfg, problems = _trot_problems(24, seed=5)
    mass, _, inertia = LegKinematics(cfg.payload_mass).composite_inertia(go2.STAND_Q)
    f32 = jnp.float32
    w, batch = _weights_and_batch(cfg, mass, inertia, problems)
    runs = {}
    for kkt in ("inverse", "riccati"):
        runs[kkt] = jax.jit(jax.vmap(lambda pb: solve_mpc(w, pb, jnp.zeros(120, f32), jnp.zeros(200, f32),
                                                          jnp.asarray(False), iterations=40, rho=0.001, kkt=kkt)))(batch)
    (f_inv, s_inv), (f_ric, s_ric) = runs["inverse"], runs["riccati"]
    f_inv, f_ric = np.asarray(f_inv, float), np.asarray(f_ric, float)
    # forces of up to ~150 N: first-step net forces within 0.05 N, every force within 1 N
    assert np.abs(f_inv[:, 0].sum(1) - f_ric[:, 0].sum(1)).max() < 0.05
    assert np.abs(f_inv - f_ric).max() < 1.0
    assert np.allclose(np.asarray(s_inv.prim_res), np.asarray(s_ric.prim_res), atol=0.5)
    with pytest.raises(ValueError, match="kkt"):
        solve_mpc(w, MpcProblem(*(a[0] for a in batch)), jnp.zeros(120, f32), jnp.zeros(200, f32),
                  jnp.asarray(False), kkt="lu")


def test_block_diagonal_constraints_give_the_dense_iteration():
    """solve_qp with C as its blocks (what the MPC passes) follows the dense-C iteration to float32 rounding."""
    from talk2escape.control.jax_qp import BlockDiag, solve_qp

    rng = np.random.default_rng(3)
    nb, r, c = 6, 5, 3
    A = rng.normal(size=(nb * c, nb * c))
    P = jnp.asarray(A @ A.T + 0.1 * np.eye(nb * c), jnp.float32)
    q = jnp.asarray(rng.normal(size=nb * c), jnp.float32)
    blocks = BlockDiag(jnp.asarray(rng.normal(size=(nb, r, c)), jnp.float32))
    lo = jnp.asarray(np.where(rng.random(nb * r) < 0.3, -np.inf, -1.0), jnp.float32)
    hi = jnp.asarray(np.where(rng.random(nb * r) < 0.3, np.inf, 1.0), jnp.float32)
    dense = solve_qp(P, q, blocks.dense(), lo, hi, iterations=60, rho=0.1)
    block = solve_qp(P, q, blocks, lo, hi, iterations=60, rho=0.1)
    assert np.allclose(np.asarray(dense.x), np.asarray(block.x), atol=1e-4, rtol=1e-4)
    assert np.allclose(np.asarray(dense.y), np.asarray(block.y), atol=1e-3, rtol=1e-3)


def test_bench_mjx_chunks_a_population_that_exceeds_the_chunk_size():
    from talk2escape.bench.mjx import plan_chunks, xla_bytes

    assert plan_chunks(4096) == (1, 4096)
    assert plan_chunks(65536, max_chunk=16384) == (4, 16384)
    assert plan_chunks(65536, chunk_batch=8192) == (8, 8192)
    assert plan_chunks(10, chunk_batch=4) == (3, 4)  # the last chunk is padded
    assert plan_chunks(3, chunk_batch=8) == (1, 3)
    with pytest.raises(ValueError):
        plan_chunks(8, chunk_batch=-1)
    assert xla_bytes({"argument": 10, "output": 5, "alias": 5, "temp": 100}) == 110 and xla_bytes(None) is None


EQUIVALENCE_PROFILE = (
    ("stand", 0.5, (0.0, 0.0, 0.0)),
    ("forward", 1.5, (0.5, 0.0, 0.0)),
    ("turn", 1.0, (0.0, 0.0, 1.0)),
)


def test_jax_controller_on_mjx_matches_the_cpu_controller():
    """The same scenario on both; velocity traces within 0.05 m/s RMS, no fall."""
    from talk2escape.bench.mjx import run_mjx_bench

    r = run_mjx_bench(RunConfig(), batch=2, seconds=3.0, profile=EQUIVALENCE_PROFILE)
    eq = r["equivalence"]
    assert r["device"].startswith("cpu")
    assert r["equivalence_vel_rms_mps"] < 0.05, eq
    assert eq["vx_rms_mps"] < 0.05 and eq["vy_rms_mps"] < 0.05
    assert not eq["cpu_fell"] and not eq["mjx_robot0_fell"] and r["falls"] == 0
    # both controllers actually walked: forward speed reached and the turn followed
    assert eq["cpu_vel_rmse"][0] < 0.1 and eq["mjx_vel_rmse"][0] < 0.1
    assert eq["cpu_vel_rmse"][2] < 0.15 and eq["mjx_vel_rmse"][2] < 0.15
    assert abs(eq["cpu_mpc_solves"] - eq["mjx_mpc_solves"]) <= 0.1 * eq["cpu_mpc_solves"]


@pytest.mark.slow  # ~90 s of XLA compilation on the CPU; the equivalence test above covers the rollout in CI
def test_population_evaluator_scores_a_batch_of_parameter_sets():
    """One rollout scores several parameter sets over seeds; a set that gives up (fall_angle tiny) falls."""
    from talk2escape.tuning.mjx_population import FALL_PENALTY, PopulationEvaluator, _from_unit, _to_unit

    space = {"raibert_k": (0.05, 0.35, False), "fall_angle": (0.005, 1.2, True)}
    profile = (("stand", 0.3, (0.0, 0.0, 0.0)), ("forward", 0.9, (0.5, 0.0, 0.0)))
    ev = PopulationEvaluator(RunConfig(), space, population=3, seeds=[0, 1], profile=profile, pushes_per_robot=1)
    cands = [{}, {"fall_angle": 0.005}, {"raibert_k": 0.2}]
    out = ev.evaluate(cands)
    scores, falls = out["scores"], out["falls"]
    assert ev.batch == 6 and scores.shape == (3,)
    assert falls[0] == 0 and falls[2] == 0 and scores[0] < 1.0 and scores[2] < 1.0
    assert falls[1] == 2 and scores[1] > FALL_PENALTY  # both seeds fell
    again = ev.evaluate(cands)["scores"]  # same compiled rollout, same seeds: deterministic
    assert np.allclose(again, scores)
    x = _to_unit(space, {"raibert_k": 0.2, "fall_angle": 0.1})
    back = _from_unit(space, x)
    assert back["raibert_k"] == pytest.approx(0.2) and back["fall_angle"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="locomotion.q_weights"):
        PopulationEvaluator(RunConfig(), {"q_weights": (0.0, 1.0, False)}, population=2, seeds=[0])
