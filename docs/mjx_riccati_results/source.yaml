order: 32.5
title: "MJX: the MPC's KKT systems by a Riccati recursion instead of an inverse, and one chunk of 65536"
setting: >-
  `t2e bench mjx --json --seconds 6` with the shipped locomotion defaults, the batched MPC's ADMM solving each
  iteration's KKT system either with the condensed 120 x 120 matrix inverted once per solve (`mjx.qp_kkt=inverse`, the
  previous way) or by a Riccati recursion over the horizon on the MPC's dynamics (`mjx.qp_kkt=riccati`, now the
  default: `control/jax_qp.py: lqr_kkt_solver`; same iteration and iterates, float32 rounding apart). On one H100, back
  to back on one machine: 16384 robots and 32768 and 65536 robots in one chunk each with the Riccati solves (first
  call), then 16384 and 65536 in one chunk with the inverse (second call, same machine). On one H200 (another day's
  machine, one call): 16384 with each, then the Riccati one with `--breakdown`.
measured: >-
  the working tree of this change (MJX code as committed with it) on one NVIDIA H100 80GB HBM3 (81559 MiB, driver
  580.178.04) and one NVIDIA H200 (143771 MiB), JAX 0.11.2, mujoco-mjx 3.17.0; the CPU reference on the machine's
  CPU (one process); one JSON file per run
commands:
  - "t2e bench mjx --json --seconds 6 --batch 16384                                                 # h100_riccati_b16384.json"
  - "t2e bench mjx --json --seconds 6 --batch 32768 --chunk-batch 32768 --no-cpu-reference          # h100_riccati_b32768.json"
  - "t2e bench mjx --json --seconds 6 --batch 65536 --chunk-batch 65536 --no-cpu-reference          # h100_riccati_b65536.json"
  - "t2e bench mjx --json --seconds 6 --batch 16384 --set mjx.qp_kkt=inverse                        # h100_inverse_b16384.json"
  - "t2e bench mjx --json --seconds 6 --batch 65536 --chunk-batch 65536 --no-cpu-reference --set mjx.qp_kkt=inverse"
  - "bash scripts/mjx_device_runs.sh G; bash scripts/mjx_device_runs.sh H   # the H100 runs, two calls on one machine"
  - "bash scripts/mjx_device_runs.sh E   # the H200 runs"
notes:
  - "On the H100, same machine: 16384 robots 2.52 M steps/s with the Riccati solves against 2.17 M with the inverse (1.16x), 65536 robots in one chunk 2.68 M against 2.26 M (1.18x). Equivalence with the CPU controller 0.0131 m/s both ways, the same tracking RMSE to four digits, no falls. Device memory 140-146 kB per robot against 232-237 kB."
  - "On the H200: 2.79 M against 2.38 M steps/s at 16384 (1.17x). One batched MPC solve at 16384 robots: 21.1 ms (was 32 ms), of which the setup (one iteration: condensing, scaling and the Riccati gains) 6.5 ms (was 18.6 ms); the 39 further iterations cost 14.6 ms (13.6 ms with the inverse: the sweeps are 20 small sequential steps where the inverse was one product). The physics step stays 4.04 ms a tick: 12.1 s of the 17.7 s rollout."
  - "Tried and not kept (H200, a machine of its own, against a Riccati baseline there; the sweeps then arranged with one product per step in the chain and the rest over all steps at once, which was no faster and was reverted): the 3-pass TF32 product preset for the whole rollout, 21 % slower (`mjx.matmul_precision=TF32_TF32_F32_X3`: kept as a setting, default float32); 3 line-search iterations instead of 4, 1 % faster, not changed."
  - "Throughput grows with the chunk past 16384 (2.52 / 2.57 / 2.68 M at 16384 / 32768 / 65536 on the H100), so chunks are now up to 65536 robots by default (MAX_CHUNK), fewer where XLA's memory analysis says they do not fit."
  - "Goal not met: the best is 2.68 M steps/s on the H100 (65536 robots, one chunk) against the 3 M asked; 2.79 M at 16384 on an H200. The physics step alone is 69 % of the rollout."
