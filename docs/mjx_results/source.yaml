order: 30
title: "Thousands of Go2s at once: the controller in JAX on MuJoCo MJX"
setting: >-
  `t2e bench mjx` runs the `t2e bench locomotion` command profile (cut at `--seconds`) on a batch of robots under
  the JAX controller on MJX (ground-truth state), and the CPU controller on the same profile in the same run.
  `t2e bench mjx-tune` runs CMA-ES over six locomotion parameters, each generation one batched rollout with
  seeded pushes, and re-scores the default and the best on the CPU controller (`t2e bench locomotion --push`).
  Both ran with the hand-set locomotion parameters of the time, which `locomotion_untuned.yaml` restores.
measured: >-
  commits 805ef37 and 54b307e on one NVIDIA H200 with JAX 0.11.2 and mujoco-mjx 3.17.0, the CPU figures on that
  machine's CPU (one process); one JSON file per run
config_args: "-c talk2escape/assets/configs/locomotion_untuned.yaml"
commands:
  - "t2e bench mjx --json --batch 4096 -c talk2escape/assets/configs/locomotion_untuned.yaml   # the other rows: the flags in their command column"
  - "t2e bench mjx-tune --json --population 16 --seeds 64 --generations 3 -c talk2escape/assets/configs/locomotion_untuned.yaml"
notes:
  - "The population search is three generations on a small budget, not a shipped result; its generation 0 had robots whose simulation diverged, which were not yet counted as falls (they are now)."
