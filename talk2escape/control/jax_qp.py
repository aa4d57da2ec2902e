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
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

EQ_RHO_FACTOR = 1e3
SIGMA = 1e-6
ALPHA = 1.6


class QpSolution(NamedTuple):
    x: jax.Array  # primal solution
    y: jax.Array  # constraint multipliers
    prim_res: jax.Array  # ||C x - z||_inf (unscaled) after the last iteration
    dual_res: jax.Array  # ||P x + q + C^T y||_inf (unscaled)


def solve_qp(P: jax.Array, q: jax.Array, C: jax.Array, l: jax.Array, u: jax.Array,
             x0: jax.Array | None = None, y0: jax.Array | None = None,
             iterations: int = 40, rho: float | jax.Array = 0.001) -> QpSolution:
    """One QP (no batch dimension). ``l``/``u`` may hold -inf/inf; ``iterations`` is static."""
    n, m = q.shape[0], l.shape[0]
    dt = P.dtype
    # ---- scaling: D (variables) from P's diagonal, E (rows) to unit row norms, c (cost) -------------
    d = 1.0 / jnp.sqrt(jnp.maximum(jnp.diag(P), 1e-12))
    Ps = P * d[:, None] * d[None, :]
    Cd = C * d[None, :]
    e = 1.0 / jnp.maximum(jnp.linalg.norm(Cd, axis=1), 1e-12)
    Cs = Cd * e[:, None]
    qs = q * d
    c = 1.0 / jnp.maximum(jnp.max(jnp.abs(qs)), 1.0)  # cost scaling keeps the iterates O(1)
    Ps, qs = Ps * c, qs * c
    ls, us = l * e, u * e
    eq = jnp.abs(u - l) < 1e-9
    rho_v = jnp.where(eq, rho * EQ_RHO_FACTOR, rho).astype(dt)
    K = Ps + SIGMA * jnp.eye(n, dtype=dt) + (Cs.T * rho_v[None, :]) @ Cs
    L = jnp.linalg.cholesky(K)
    Kinv = jax.scipy.linalg.cho_solve((L, True), jnp.eye(n, dtype=dt))
    # ---- warm start in the scaled variables ----------------------------------------------------------
    xs = jnp.zeros(n, dt) if x0 is None else x0 / d
    ys = jnp.zeros(m, dt) if y0 is None else y0 * c / e
    zs = jnp.clip(Cs @ xs, ls, us)

    def body(_, carry):
        x, z, y = carry
        xt = Kinv @ (SIGMA * x - qs + Cs.T @ (rho_v * z - y))
        zt = Cs @ xt
        x_new = ALPHA * xt + (1.0 - ALPHA) * x
        zr = ALPHA * zt + (1.0 - ALPHA) * z
        z_new = jnp.clip(zr + y / rho_v, ls, us)
        y_new = y + rho_v * (zr - z_new)
        return x_new, z_new, y_new

    xs, zs, ys = jax.lax.fori_loop(0, iterations, body, (xs, zs, ys))
    x = xs * d
    y = ys * e / c
    Cx = C @ x
    prim = jnp.max(jnp.abs(Cx - jnp.clip(Cx, l, u)))
    dual = jnp.max(jnp.abs(P @ x + q + C.T @ y))
    return QpSolution(x=x, y=y, prim_res=prim, dual_res=dual)
