"""The convex MPC of :mod:`talk2escape.control.mpc` in JAX, condensed and solved by :mod:`jax_qp`.

Same model, cost and constraints as :class:`~talk2escape.control.mpc.ConvexMpc` (single rigid body,
forward Euler at ``dt``, linearised about each step's reference yaw, friction pyramid, swing feet
forced to zero). The CPU version is OSQP on the sparse problem over states and forces; here the
dynamics are eliminated (``X = Phi x0 + Gamma U``) so that the QP is dense over the 12 N forces
only, which a batched fixed-iteration ADMM solves on a GPU. Both are the same QP: their solutions
differ by the solvers' tolerances (tests/test_mjx.py compares them).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from talk2escape.control.jax_qp import BlockDiag, CondensedHessian, solve_qp

NX = 12
NU = 12
GRAVITY = 9.81


class MpcProblem(NamedTuple):
    """One MPC cycle's inputs (no batch dimension); shapes for horizon N."""

    x0: jax.Array  # (12,) roll pitch yaw, p, omega (world), v
    x_ref: jax.Array  # (N, 12) reference for x_1 .. x_N
    r_feet: jax.Array  # (N, 4, 3) CoM -> foot, world, at the step each force acts
    contact: jax.Array  # (N, 4) bool stance schedule
    accel_bias: jax.Array  # (3,) estimated unmodelled trunk acceleration, world
    shift: jax.Array  # () bool: warm-start from the previous plan moved one step on


class MpcWeights(NamedTuple):
    """The tunable numbers of the MPC (batched like every other parameter)."""

    mass: jax.Array  # ()
    inertia_body: jax.Array  # (3, 3)
    dt: jax.Array  # ()
    mu: jax.Array  # ()
    fz_max: jax.Array  # ()
    q_weights: jax.Array  # (12,)
    r_weight: jax.Array  # ()
    terminal_weight: jax.Array  # ()


def skew(r: jax.Array) -> jax.Array:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    z = jnp.zeros_like(r[..., 0])
    return jnp.stack([
        jnp.stack([z, -r[..., 2], r[..., 1]], -1),
        jnp.stack([r[..., 2], z, -r[..., 0]], -1),
        jnp.stack([-r[..., 1], r[..., 0], z], -1),
    ], -2)


def _rotz(yaw: jax.Array) -> jax.Array:
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, -s, z], -1), jnp.stack([s, c, z], -1), jnp.stack([z, z, o], -1)], -2)


def condensed_qp(w: MpcWeights, pb: MpcProblem):
    """(P, q, C, l, u) of the MPC QP over the forces U = [u_0 .. u_{N-1}] (12 N)."""
    H, q, C, l, u, X_free, Gam = condensed_parts(w, pb)
    P = 2.0 * ((Gam.T * H.q_state[None, :]) @ Gam + H.r * jnp.eye(q.shape[0], dtype=q.dtype))
    return P, q, C, l, u, X_free, Gam


def condensed_parts(w: MpcWeights, pb: MpcProblem):
    """As :func:`condensed_qp`, with ``P`` kept as its dynamics (a :class:`~talk2escape.control.jax_qp.CondensedHessian`)."""
    N = pb.x_ref.shape[0]
    dt, m = w.dt, w.mass
    dtype = pb.x0.dtype
    yaw_steps = jnp.concatenate([pb.x0[2:3], pb.x_ref[:-1, 2]])  # A_k, B_k use the yaw at x_k
    Rz = _rotz(yaw_steps)  # (N, 3, 3)
    I_inv = jnp.linalg.inv(w.inertia_body)
    Iw_inv = Rz @ I_inv @ jnp.swapaxes(Rz, 1, 2)  # (N, 3, 3)
    eye3 = jnp.eye(3, dtype=dtype)
    # A_k = I + dt [[0 0 Rz^T 0], [0 0 0 I], 0, 0]
    A = jnp.tile(jnp.eye(NX, dtype=dtype), (N, 1, 1))
    A = A.at[:, 0:3, 6:9].add(dt * jnp.swapaxes(Rz, 1, 2))
    A = A.at[:, 3:6, 9:12].add(dt * eye3)
    # B_k: omega rows dt I_w^-1 [r_j]x, v rows dt/m I, per foot j
    Bw = dt * jnp.einsum("kab,kjbc->kajc", Iw_inv, skew(pb.r_feet)).reshape(N, 3, NU)
    Bv = jnp.tile(dt / m * eye3, (1, 4))[None].repeat(N, 0)
    B = jnp.zeros((N, NX, NU), dtype).at[:, 6:9, :].set(Bw).at[:, 9:12, :].set(Bv)
    c = jnp.zeros(NX, dtype).at[9:12].set(pb.accel_bias * dt).at[11].add(-GRAVITY * dt)
    # condense: x_{k+1} = A_k x_k + B_k u_k + c
    x = pb.x0
    G = jnp.zeros((NX, NU * N), dtype)
    frees, gams = [], []
    for k in range(N):
        x = A[k] @ x + c
        G = (A[k] @ G).at[:, NU * k:NU * (k + 1)].add(B[k])
        frees.append(x)
        gams.append(G)
    X_free = jnp.stack(frees)  # (N, 12)
    Gam = jnp.concatenate(gams, 0)  # (12 N, 12 N)
    Qs = jnp.tile(w.q_weights, (N, 1)).at[-1].multiply(w.terminal_weight).reshape(-1)
    H = CondensedHessian(A=A, B=B, gamma=Gam, q_state=Qs, r=w.r_weight)
    q = 2.0 * (Gam.T * Qs[None, :]) @ (X_free - pb.x_ref).reshape(-1)
    C = jnp.kron(jnp.eye(4 * N, dtype=dtype), friction_block(w.mu, dtype))  # (20 N, 12 N)
    inf = jnp.inf
    l = jnp.tile(jnp.array([-inf, 0.0, -inf, 0.0, 0.0], dtype), 4 * N)
    fz_hi = jnp.where(pb.contact.reshape(-1), w.fz_max, 0.0).astype(dtype)  # (4 N,)
    u = jnp.stack([jnp.zeros_like(fz_hi), jnp.full_like(fz_hi, inf), jnp.zeros_like(fz_hi),
                   jnp.full_like(fz_hi, inf), fz_hi], -1).reshape(-1)
    return H, q, C, l, u, X_free, Gam


def friction_block(mu: jax.Array, dtype) -> jax.Array:
    """(5, 3): one foot's friction pyramid and normal-force rows (bounds in :func:`condensed_qp`)."""
    block = jnp.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], dtype)
    return block.at[:, 2].set(jnp.stack([-mu, mu, -mu, mu, jnp.ones_like(mu)]).astype(dtype))


def solve_mpc(w: MpcWeights, pb: MpcProblem, warm_x: jax.Array, warm_y: jax.Array, has_warm: jax.Array,
              iterations: int = 40, rho: float = 0.001, dense_constraints: bool = False, kkt: str = "riccati"):
    """Forces (N, 4, 3) and the (unshifted) solution / multipliers to warm-start the next cycle.

    The constraint matrix goes to the solver as its 5 x 3 blocks (one per foot and step,
    :class:`~talk2escape.control.jax_qp.BlockDiag`); ``dense_constraints`` passes the dense matrix instead
    (the same QP and iteration, more memory traffic per iteration). ``kkt``: how each ADMM iteration solves its
    linear system: ``inverse`` (the condensed 120 x 120 KKT matrix inverted once per solve) or ``riccati`` (a
    Riccati recursion over the horizon on the dynamics; same iterates, rounding apart). The Riccati recursion
    needs the constraints as their blocks, so it ignores ``dense_constraints``.
    """
    if kkt not in ("inverse", "riccati"):
        raise ValueError(f"solve_mpc: kkt must be 'inverse' or 'riccati', got {kkt!r}")
    N = pb.x_ref.shape[0]
    if kkt == "riccati":
        P, q, C, l, u, _, _ = condensed_parts(w, pb)
    else:
        P, q, C, l, u, _, _ = condensed_qp(w, pb)
    if not dense_constraints or kkt == "riccati":
        C = BlockDiag(jnp.broadcast_to(friction_block(w.mu, q.dtype), (4 * N, 5, NU // 4)))
    xs = jnp.concatenate([warm_x[NU:], warm_x[-NU:]])
    ys = jnp.concatenate([warm_y[20:], warm_y[-20:]])
    x0 = jnp.where(pb.shift, xs, warm_x)
    y0 = jnp.where(pb.shift, ys, warm_y)
    x0 = jnp.where(has_warm, x0, 0.0)
    y0 = jnp.where(has_warm, y0, 0.0)
    sol = solve_qp(P, q, C, l, u, x0=x0, y0=y0, iterations=iterations, rho=rho)
    return sol.x.reshape(N, 4, 3), sol
