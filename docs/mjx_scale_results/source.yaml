order: 31
title: "MJX past 4096 robots: chunks, device memory and the compilation cache"
setting: >-
  `t2e bench mjx` with the shipped locomotion defaults on one GPU, 6 simulated seconds per robot, the four runs one
  after another on one machine with one compilation cache (`T2E_JAX_CACHE`): 4096 robots cold (with the CPU
  reference), 16384 cold for that shape (with `--breakdown`), 16384 again (warm cache), 65536 (four chunks of 16384
  through the program compiled for 16384).
measured: >-
  one NVIDIA H200 (143771 MiB, driver 580.178.04) with JAX 0.11.2 and mujoco-mjx 3.17.0, the CPU reference on that
  machine's CPU (one process); one JSON file per run. No H100 came for this run
commands:
  - "export T2E_JAX_CACHE=/tmp/jaxcache"
  - "t2e bench mjx --json --seconds 6 --batch 4096"
  - "t2e bench mjx --json --seconds 6 --batch 16384 --breakdown --no-cpu-reference"
  - "t2e bench mjx --json --seconds 6 --batch 16384 --no-cpu-reference"
  - "t2e bench mjx --json --seconds 6 --batch 65536 --no-cpu-reference"
  - "t2e bench mjx --json --seconds 1 --batch 16384 --no-cpu-reference --breakdown   # h200_b16384_1s_parts.json, a later machine"
  - "python3 scripts/probe_batched_inverse.py"
notes:
  - "Throughput stops growing past 16384 robots a chunk: 65536 runs at the same 2.2 M steps/s as 16384, in four chunks of 22 s."
  - "The MPC is solved on 251 of the 3000 ticks (share 0.084) but costs 38 ms at 16384 robots against 4 ms for the physics step, so it takes 43 % of the rollout."
  - "Inside the MPC (h200_b16384_1s_parts.json): 38.0 ms per solve, 23.9 ms with a single ADMM iteration, so the setup (condensing, scaling, the KKT matrix's factorisation and explicit inverse) is 62 % of it and the 39 other iterations 14 ms. scripts/probe_batched_inverse.py at 16384 random 120 x 120 SPD matrices: Cholesky 5.3 ms, Cholesky + cho_solve against the identity (the solver's way) 20.0 ms, Cholesky + triangular inverse 14.2 ms, LU inverse 21.9 ms; 40 batched matrix-vector products 11.0 ms. The explicit inverse is the first thing to make cheaper: the solver now forms it as L^-T L^-1 (after these runs; its gain in the rollout is not measured yet)."
  - "Goal not met: 2.22 M steps/s with the controller at the best chunk (16384) against the 3 M asked; warm-cache compile 13 s (goal 30 s: met); 16384 and 65536 finish."
