order: 32
title: "MJX: the MPC's KKT inverse three ways, in the rollout"
setting: >-
  `t2e bench mjx --json --seconds 6 --batch 16384 --no-cpu-reference` three times in one call on one machine, the
  ADMM solver's explicit inverse of its KKT matrix (`control/jax_qp.py`) formed as L^-T L^-1 (Cholesky, one
  triangular inverse and a product: the shipped way, `h200_tri_b16384.json`, run with `--breakdown`), as
  `cho_solve` against the identity (two triangular solves: the previous way) and as `jnp.linalg.inv` (LU), each a
  one-line change of that file on the machine.
measured: >-
  commit 71e392b on one NVIDIA H200 (143771 MiB, driver 580.178.04), JAX 0.11.2, mujoco-mjx 3.17.0; the three runs
  back to back, one compilation cache
commands:
  - "bash scripts/mjx_device_runs.sh A   # on the device machine: the three runs (B: the section above)"
notes:
  - "Steps per second: L^-T L^-1 2.385 M, cho_solve 2.229 M (-6.6 %), LU inverse 2.196 M (-7.9 %); the same velocity errors to the fourth digit and no falls in all three."
