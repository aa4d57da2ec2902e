"""A fixed-iteration OSQP-style ADMM solver for small dense QPs, in JAX (vmap it over a batch).

    minimise 0.5 x^T P x + q^T x   subject to   l <= C x <= u

The iteration is OSQP's (Stellato et al., 2020) with over-relaxation ``alpha`` and a per-row penalty
(``rho`` on inequality rows, ``1e3 rho`` on equality rows, as OSQP does), on a problem scaled so that
``P`` has a unit diagonal and every row of ``C`` unit norm (a one-pass version of OSQP's Ruiz
equilibration). The KKT matrix is factored once per solve (Cholesky) and inverted, so that each of the
fixed number of iterations is two small matrix-vector products: on a GPU a batch of problems then
runs as a few batched matrix products, with no data-dependent control flow (``jit``/``vmap``
friendly). There is no convergence test: the caller chooses ``iterations`` by measurement against
OSQP (docs/mjx.md).

Warm start: pass the previous solution ``x`` and constraint multipliers ``y`` (unscaled).

``P`` may be a :class:`CondensedHessian` (a condensed MPC's cost, kept as its dynamics): then the KKT system
of every iteration is solved by a Riccati recursion over the horizon (:func:`lqr_kkt_solver`) instead of an
explicit inverse. Same iteration and iterates (rounding apart); the setup is a few 12 x 12 products per step
instead of a 120 x 120 factorisation and inverse, the iterations a sweep back and forth over the horizon.

``C`` may be a :class:`BlockDiag` (the MPC's friction pyramids: one 5 x 3 block per foot and step): the
same iteration, with ``C x`` and ``C^T y`` as small per-block products, so that each iteration reads the
inverted KKT matrix and no dense ``C`` (on a GPU the iterations are memory-bound: the dense ``C`` of the
MPC is 1.7 times the size of the KKT inverse and is read twice per iteration).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

EQ_RHO_FACTOR = 1e3
SIGMA = 1e-6
ALPHA = 1.6


class BlockDiag(NamedTuple):
    """A block-diagonal constraint matrix: ``blocks`` (nb, r, c) is ``C`` = diag(blocks) of shape (nb r, nb c)."""

    blocks: jax.Array

    def dense(self) -> jax.Array:
        nb, r, c = self.blocks.shape
        eye = jnp.eye(nb, dtype=self.blocks.dtype)
        return (eye[:, None, :, None] * self.blocks[:, :, None, :]).reshape(nb * r, nb * c)


def _block_ops(blocks: jax.Array):
    nb, r, c = blocks.shape
    mul = lambda x: jnp.einsum("brc,bc->br", blocks, x.reshape(nb, c)).reshape(-1)  # noqa: E731
    tmul = lambda y: jnp.einsum("brc,br->bc", blocks, y.reshape(nb, r)).reshape(-1)  # noqa: E731
    return mul, tmul


class CondensedHessian(NamedTuple):
    """``P = 2 (Gam^T diag(q_state) Gam + r I)``, never formed: ``Gam`` maps the inputs ``u_0 .. u_{N-1}`` to
    the states ``x_1 .. x_N`` of ``x_{k+1} = A_k x_k + B_k u_k`` from ``x_0 = 0``."""

    A: jax.Array  # (N, nx, nx)
    B: jax.Array  # (N, nx, nu)
    gamma: jax.Array  # (N nx, N nu)
    q_state: jax.Array  # (N nx,) diagonal state weights of x_1 .. x_N
    r: jax.Array  # () input weight

    def diag(self) -> jax.Array:
        return 2.0 * (jnp.einsum("i,ij,ij->j", self.q_state, self.gamma, self.gamma) + self.r)

    def matvec(self, x: jax.Array) -> jax.Array:
        return 2.0 * (self.gamma.T @ (self.q_state * (self.gamma @ x)) + self.r * x)


def _sym(a: jax.Array) -> jax.Array:
    return 0.5 * (a + a.T)


def lqr_kkt_solver(A: jax.Array, B: jax.Array, q_state: jax.Array, R: jax.Array):
    """``w -> M^-1 w`` for ``M = Gam^T diag(q_state) Gam + blockdiag(R)`` (``Gam`` as in :class:`CondensedHessian`,
    ``R`` (N, nu, nu) one block per step): ``M u = w`` is the optimality condition of the LQR problem
    min sum_k 0.5 u_k^T R_k u_k - w_k^T u_k + 0.5 x_{k+1}^T Q_{k+1} x_{k+1}, x_0 = 0, whose Riccati recursion
    (gains set up here, once) solves it in one backward and one forward sweep."""
    N, nx, nu = B.shape
    Q = q_state.reshape(N, nx)  # Q[k] weighs x_{k+1}
    V = jnp.diag(Q[N - 1])
    H_inv, gains, cross = [None] * N, [None] * N, [None] * N
    for k in reversed(range(N)):
        VB = V @ B[k]
        H = _sym(R[k] + B[k].T @ VB)
        G = VB.T @ A[k]  # B^T V A
        Hi = _sym(jnp.linalg.inv(H))
        H_inv[k], gains[k], cross[k] = Hi, Hi @ G, G
        if k > 0:
            V = _sym(jnp.diag(Q[k - 1]) + A[k].T @ V @ A[k] - G.T @ gains[k])

    def solve(w: jax.Array) -> jax.Array:
        w = w.reshape(N, nu)
        v = jnp.zeros(nx, w.dtype)
        h = [None] * N
        for k in reversed(range(N)):
            h[k] = H_inv[k] @ (B[k].T @ v - w[k])
            v = A[k].T @ v - cross[k].T @ h[k]
        x, us = jnp.zeros(nx, w.dtype), []
        for k in range(N):
            u = -(gains[k] @ x) - h[k]
            x = A[k] @ x + B[k] @ u
            us.append(u)
        return jnp.concatenate(us)

    return solve


class QpSolution(NamedTuple):
    x: jax.Array  # primal solution
    y: jax.Array  # constraint multipliers
    prim_res: jax.Array  # ||C x - z||_inf (unscaled) after the last iteration
    dual_res: jax.Array  # ||P x + q + C^T y||_inf (unscaled)


def solve_qp(P: jax.Array, q: jax.Array, C: "jax.Array | BlockDiag", l: jax.Array, u: jax.Array,
             x0: jax.Array | None = None, y0: jax.Array | None = None,
             iterations: int = 40, rho: float | jax.Array = 0.001) -> QpSolution:
    """One QP (no batch dimension). ``l``/``u`` may hold -inf/inf; ``iterations`` is static. ``C``: dense (m, n)
    or a :class:`BlockDiag` whose rows and columns follow the blocks."""
    n, m = q.shape[0], l.shape[0]
    dt = q.dtype
    blocky = isinstance(C, BlockDiag)
    condensed = isinstance(P, CondensedHessian)
    if condensed and not blocky:
        raise ValueError("solve_qp: a CondensedHessian needs its constraints as a BlockDiag")
    # ---- scaling: D (variables) from P's diagonal, E (rows) to unit row norms, c (cost) -------------
    d = 1.0 / jnp.sqrt(jnp.maximum(P.diag() if condensed else jnp.diag(P), 1e-12))
    if blocky:
        nb, r, cc = C.blocks.shape
        Bd = C.blocks * d.reshape(nb, 1, cc)
        e = 1.0 / jnp.maximum(jnp.linalg.norm(Bd, axis=2), 1e-12)  # (nb, r)
        Bs = Bd * e[:, :, None]
        e = e.reshape(-1)
        c_mul, c_tmul = _block_ops(Bs)
        o_mul, o_tmul = _block_ops(C.blocks)
    else:
        Cd = C * d[None, :]
        e = 1.0 / jnp.maximum(jnp.linalg.norm(Cd, axis=1), 1e-12)
        Cs = Cd * e[:, None]
        c_mul, c_tmul = (lambda x: Cs @ x), (lambda y: Cs.T @ y)
        o_mul, o_tmul = (lambda x: C @ x), (lambda y: C.T @ y)
    qs = q * d
    c = 1.0 / jnp.maximum(jnp.max(jnp.abs(qs)), 1.0)  # cost scaling keeps the iterates O(1)
    qs = qs * c
    ls, us = l * e, u * e
    eq = jnp.abs(u - l) < 1e-9
    rho_v = jnp.where(eq, rho * EQ_RHO_FACTOR, rho).astype(dt)
    if blocky:  # C^T diag(rho) C is block diagonal: (nb, c, c)
        BtB = jnp.einsum("brc,br,brd->bcd", Bs, rho_v.reshape(nb, r), Bs)
    if condensed:
        # K = (Gam D)^T (2c Q) (Gam D) + 2cr D^2 + sigma I + C_s^T rho C_s: an LQR whose B_k has D's columns
        N, nx, nu = P.B.shape
        per_step = nu // cc
        eye = jnp.eye(per_step, dtype=dt)
        BtB_steps = (eye[None, :, None, :, None] * BtB.reshape(N, per_step, cc, 1, cc)).reshape(N, nu, nu)
        R = BtB_steps + (2.0 * c * P.r * d * d + SIGMA).reshape(N, nu)[:, :, None] * jnp.eye(nu, dtype=dt)
        kkt_solve = lqr_kkt_solver(P.A, P.B * d.reshape(N, 1, nu), 2.0 * c * P.q_state, R)
    else:
        K = P * d[:, None] * d[None, :] * c + SIGMA * jnp.eye(n, dtype=dt)
        if blocky:  # added on K's diagonal blocks
            idx = jnp.arange(nb)
            K = K.reshape(nb, cc, nb, cc).at[idx, :, idx, :].add(BtB).reshape(n, n)
        else:
            K = K + (Cs.T * rho_v[None, :]) @ Cs
        L = jnp.linalg.cholesky(K)
        # K^-1 = L^-T L^-1: one triangular inverse and a product, which a GPU runs batched faster than cho_solve
        # against the identity (two triangular solves); scripts/probe_batched_inverse.py measures both
        Li = jax.scipy.linalg.solve_triangular(L, jnp.eye(n, dtype=dt), lower=True)
        Kinv = Li.T @ Li
        kkt_solve = lambda v: Kinv @ v  # noqa: E731
    # ---- warm start in the scaled variables ----------------------------------------------------------
    xs = jnp.zeros(n, dt) if x0 is None else x0 / d
    ys = jnp.zeros(m, dt) if y0 is None else y0 * c / e
    zs = jnp.clip(c_mul(xs), ls, us)

    def body(_, carry):
        x, z, y = carry
        xt = kkt_solve(SIGMA * x - qs + c_tmul(rho_v * z - y))
        zt = c_mul(xt)
        x_new = ALPHA * xt + (1.0 - ALPHA) * x
        zr = ALPHA * zt + (1.0 - ALPHA) * z
        z_new = jnp.clip(zr + y / rho_v, ls, us)
        y_new = y + rho_v * (zr - z_new)
        return x_new, z_new, y_new

    xs, zs, ys = jax.lax.fori_loop(0, iterations, body, (xs, zs, ys))
    x = xs * d
    y = ys * e / c
    Cx = o_mul(x)
    prim = jnp.max(jnp.abs(Cx - jnp.clip(Cx, l, u)))
    dual = jnp.max(jnp.abs((P.matvec(x) if condensed else P @ x) + q + o_tmul(y)))
    return QpSolution(x=x, y=y, prim_res=prim, dual_res=dual)
