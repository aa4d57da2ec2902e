order: 60
title: "Where an episode's time goes"
setting: >-
  `t2e bench episode`: the built-in episode 1 (MapGPT-style agent, offline MLLM, deviation trigger, straight-line
  oracle) under `field` faults with kiss-icp on, timed by stage (exclusive wall time: an inner stage is charged to
  itself only). `episode_field.json` times the stages (wall and CPU); `episode_field_profile.json` runs the same
  episode under cProfile (slower) and lists the functions by their own time.
measured: >-
  commit 71e392b on a 2-core x86_64 machine (CPU only, Mesa llvmpipe rendering), one episode at a time
commands:
  - "MUJOCO_GL=egl t2e bench episode --json --cpu-breakdown > docs/episode_profile/episode_field.json"
  - "MUJOCO_GL=egl t2e bench episode --json --profile /tmp/episode.pstats > docs/episode_profile/episode_field_profile.json"
notes:
  - "The goal is 5x real time; this episode runs at 1.9x here (2.4-2.5x on the same code when the machine was quieter, CHANGELOG.md). Physics and the MPC alone (10.7 s + 6.9 s of 96 s) run at 10x; no single stage dominates: depth odometry (render, point cloud, ICP: 31 %), the 500 Hz control loop in Python (legs, estimator, stack, runner: 25 %), the tracker's IPOPT plans (11 %, about 6 ms a plan at 7.5 Hz), physics (11 %)."
  - "What was already done (CHANGELOG.md): closed-form leg kinematics, Kalman step, balance torques and MPC set-up compiled with numba; depth-only odometry renders at a lower resolution; CasADi's NLP expanded to SX and called as one Function; ICP source voxels coarser."
