order: 31.6
title: "MJX on one H100: half the ADMM iterations per MPC solve"
setting: >-
  `t2e bench mjx` with the shipped locomotion defaults except `mjx.qp_iterations`, 6 simulated seconds per robot, one
  after another on one machine with one compilation cache: 16384 robots with 20 ADMM iterations per solve (cold), 16384
  with the default 40 (same machine), 4096 with 20 and the CPU reference. The question: is the batched MPC what keeps
  the rollout under 3 M steps/s?
measured: >-
  commit 4d92ca6 (MJX code unchanged since 71e392b) on one NVIDIA H100 80GB HBM3 (81559 MiB, driver 580.178.04), JAX
  0.11.2, mujoco-mjx 3.17.0; the CPU reference on that machine's CPU; one JSON file per run, log.txt their progress
commands:
  - "t2e bench mjx --json --seconds 6 --batch 16384 --no-cpu-reference --set mjx.qp_iterations=20   # h100_b16384_qp20.json"
  - "t2e bench mjx --json --seconds 6 --batch 16384 --no-cpu-reference                              # h100_b16384_qp40.json"
  - "t2e bench mjx --json --seconds 6 --batch 4096 --set mjx.qp_iterations=20                       # h100_b4096_qp20.json"
  - "bash scripts/mjx_qp_iterations.sh   # the three, in one call on the device machine"
notes:
  - "16384 robots: 2.38 M steps/s with 20 iterations against 2.14 M with 40 on the same machine (+11 %), no falls either way. 4096 robots with 20: 1.71 M steps/s (1.61 M with 40 in the section above), equivalence with the CPU controller 0.0131 m/s, as with 40."
  - "Halving the MPC's iterations buys 11 %: at 16384 robots the 40 iterations cost (22.95 - 20.61) / 20 x 40 = 4.7 s of the 22.95 s rollout (20 %), so even no iterations at all would give about 2.7 M steps/s. The iterations are not what keeps the rollout from 3 M steps/s. The default stays 40 (docs/mjx.md's solver accuracy figures are for 30-40). The 3 M goal is not met."
  - "Compile 58.9 s cold for the first run (model built in 16.2 s on the fresh machine), 30.0 s for the second shape."
