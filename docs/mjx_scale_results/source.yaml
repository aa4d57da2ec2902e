order: 31
title: "MJX past 4096 robots: chunks, device memory and the compilation cache"
setting: >-
  `t2e bench mjx` with the shipped locomotion defaults on one GPU, 6 simulated seconds per robot, the runs one after
  another on one machine with one compilation cache (`T2E_JAX_CACHE`): 16384 robots cold (with `--breakdown`), then
  (a second call on the same machine) 16384 again (warm cache), 65536 (four chunks of 16384 through the program
  compiled for 16384) and 4096 (cold for that shape, with the CPU reference).
measured: >-
  commit 71e392b (the KKT inverse as L^-T L^-1) on one NVIDIA H200 (143771 MiB, driver 580.178.04) with JAX 0.11.2
  and mujoco-mjx 3.17.0, the CPU reference on that machine's CPU (one process); one JSON file per run. No H100
  came for these runs (three refused starts); the goal names an H100, whose memory is slower
commands:
  - "export T2E_JAX_CACHE=/tmp/jaxcache"
  - "t2e bench mjx --json --seconds 6 --batch 16384 --breakdown --no-cpu-reference   # h200_b16384_cold.json"
  - "t2e bench mjx --json --seconds 6 --batch 16384 --no-cpu-reference               # h200_b16384_warm.json"
  - "t2e bench mjx --json --seconds 6 --batch 65536 --no-cpu-reference"
  - "t2e bench mjx --json --seconds 6 --batch 4096"
  - "bash scripts/mjx_device_runs.sh B   # the last three, in one call on the device machine"
  - "python3 scripts/probe_batched_inverse.py"
notes:
  - "Throughput stops growing past 16384 robots a chunk: 65536 runs at 2.40 M steps/s in four chunks of 20.5 s, 16384 at 2.38 M, 4096 at 1.67 M (488x the CPU controller, equivalence 0.013 m/s, no falls)."
  - "The MPC is solved on 251 of the 3000 ticks (share 0.084) but costs 32 ms at 16384 robots against 4 ms for the physics step, so it takes 39 % of the rollout; 18.6 ms of a solve is its setup (one ADMM iteration: condensing, scaling, the KKT matrix's factorisation and explicit inverse), the 39 other iterations 13.6 ms."
  - "scripts/probe_batched_inverse.py at 16384 random 120 x 120 SPD matrices (an earlier machine): Cholesky 5.3 ms, Cholesky + cho_solve against the identity 20.0 ms, Cholesky + triangular inverse 14.2 ms, LU inverse 21.9 ms; 40 batched matrix-vector products 11.0 ms. In the rollout the triangular inverse gains 7 % over cho_solve (the section below)."
  - "Goal not met: 2.40 M steps/s with the controller at the best batch against the 3 M asked (on an H200; not measured on an H100); warm-cache compile 8 s (goal 30 s: met; 40 s cold); 16384 and 65536 finish."
