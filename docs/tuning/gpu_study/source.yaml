order: 21
title: "Controller tuning on a GPU: a 160-trial MJX study re-scored on the CPU"
setting: >-
  `t2e tune --backend mjx`: CMA-ES over the six locomotion fields of `talk2escape/assets/tune/mjx_space.yaml`, from
  the shipped (CPU-tuned) locomotion defaults, each generation of 16 trials one MJX rollout of 16 x 64 robots on
  the training profile with two seeded 30-60 N pushes per robot (ground-truth state). Its best trial is then
  re-scored by the CPU controller (Kalman estimator included) beside the shipped defaults on held-out seeds, with
  `t2e tune report`. The question: does the GPU-tuned set beat the CPU-tuned default on the CPU? Here it does not:
  the best MJX trial scores worse on both scenarios.
measured: >-
  the study on one NVIDIA H200 with JAX 0.11.2 and mujoco-mjx 3.17.0 (160 trials in 153 s, compile 33 s once;
  no H100 came), the re-score on a 2-core x86_64 machine (2 workers, 32 s)
commands:
  - >-
    t2e tune --backend mjx --population 16 --space talk2escape/assets/tune/mjx_space.yaml
    --scenarios push,field_payload_1kg --train-seeds 0-63 --heldout-seeds 100,101,102 --trials 160
    --study runs/tune_gpu --sampler cmaes --no-report
  - t2e tune report --study runs/tune_gpu --workers 2
notes:
  - "The MJX training score and the CPU score disagree: the batched rollouts use ground-truth state and contact forces thresholded from the constraint forces, the CPU controller the Kalman estimator and touch sensors; what the GPU search gained (0.146 to 0.142 on its own profile) does not carry over."
