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
    dt = P.dtype
    blocky = isinstance(C, BlockDiag)
    # ---- scaling: D (variables) from P's diagonal, E (rows) to unit row norms, c (cost) -------------
    d = 1.0 / jnp.sqrt(jnp.maximum(jnp.diag(P), 1e-12))
    Ps = P * d[:, None] * d[None, :]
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
    Ps, qs = Ps * c, qs * c
    ls, us = l * e, u * e
    eq = jnp.abs(u - l) < 1e-9
    rho_v = jnp.where(eq, rho * EQ_RHO_FACTOR, rho).astype(dt)
    K = Ps + SIGMA * jnp.eye(n, dtype=dt)
    if blocky:  # C^T diag(rho) C is block diagonal: (nb, c, c) added on K's diagonal blocks
        BtB = jnp.einsum("brc,br,brd->bcd", Bs, rho_v.reshape(nb, r), Bs)
        idx = jnp.arange(nb)
        K = K.reshape(nb, cc, nb, cc).at[idx, :, idx, :].add(BtB).reshape(n, n)
    else:
        K = K + (Cs.T * rho_v[None, :]) @ Cs
    L = jnp.linalg.cholesky(K)
    # K^-1 = L^-T L^-1: one triangular inverse and a product, which a GPU runs batched faster than cho_solve
    # against the identity (two triangular solves); scripts/probe_batched_inverse.py measures both
    Li = jax.scipy.linalg.solve_triangular(L, jnp.eye(n, dtype=dt), lower=True)
    Kinv = Li.T @ Li
    # ---- warm start in the scaled variables ----------------------------------------------------------
    xs = jnp.zeros(n, dt) if x0 is None else x0 / d
    ys = jnp.zeros(m, dt) if y0 is None else y0 * c / e
    zs = jnp.clip(c_mul(xs), ls, us)

    def body(_, carry):
        x, z, y = carry
        xt = Kinv @ (SIGMA * x - qs + c_tmul(rho_v * z - y))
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
    dual = jnp.max(jnp.abs(P @ x + q + o_tmul(y)))
    return QpSolution(x=x, y=y, prim_res=prim, dual_res=dual)
