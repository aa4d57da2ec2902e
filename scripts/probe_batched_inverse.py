"""Batched 120 x 120 SPD inverses on a GPU at the MPC's batch: where the MJX MPC's setup time goes.

Random SPD matrices of the condensed MPC QP's size (12 forces x 10 steps), 16384 of them: Cholesky with cho_solve
against the identity (what control/jax_qp.py does), Cholesky alone, an LU inverse, Cholesky with a triangular
inverse, and the ADMM loop's 40 batched matrix-vector products. Prints milliseconds, best of 3.
"""
import time

import jax
import jax.numpy as jnp

B, n = 16384, 120
A = jax.random.normal(jax.random.PRNGKey(0), (B, n, n), jnp.float32) / n ** 0.5
K = A @ jnp.swapaxes(A, 1, 2) + jnp.eye(n)


def timed(name, f, *args):
    compiled = jax.jit(f).lower(*args).compile()
    jax.block_until_ready(compiled(*args))
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        best = min(best, time.perf_counter() - t0)
    print(f"{name}: {1e3 * best:.2f} ms", flush=True)


def tri_inverse(k):
    li = jax.scipy.linalg.solve_triangular(jnp.linalg.cholesky(k), jnp.eye(n), lower=True)
    return li.T @ li


with jax.default_matmul_precision("float32"):
    timed("cholesky+cho_solve", lambda K: jax.vmap(
        lambda k: jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(k), True), jnp.eye(n)))(K), K)
    timed("cholesky only", lambda K: jax.vmap(jnp.linalg.cholesky)(K), K)
    timed("linalg.inv", lambda K: jnp.linalg.inv(K), K)
    timed("cholesky+tri inv", lambda K: jax.vmap(tri_inverse)(K), K)
    v = jnp.ones((B, n))
    timed("40 matvec iterations",
          lambda K, v: jax.lax.fori_loop(0, 40, lambda i, x: jnp.einsum("bij,bj->bi", K, x) * 0.01, v), K, v)
    timed("GQ@Gam 120^3", lambda K: K @ K, K)
