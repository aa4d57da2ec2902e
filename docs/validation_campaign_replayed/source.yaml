order: 40.5
title: "A validation campaign whose re-simulations walk the deployment's own waypoints"
setting: >-
  `t2e validate --campaign` on the robot of reality `random:2` (its robot values alone), four episodes: each deployed
  with `t2e deploy` against `t2e sim serve --episode ID --reality random_2_robot.yaml` (camera at 2 Hz, leg odometry,
  deviation trigger, oracle hints from the deployment's estimate, offline MLLM, at most 12 steps), the path measured
  by the bridge's ground truth; then re-simulated under the nominal and under the calibrated robot (the
  calibrated.yaml of the refined `random:2` fit above), each re-simulation with the deployment's answers in their
  order and its waypoints carried into the re-run's odometry frame. The deployments were run with the four-view
  capture fixed (each view from a frame taken at its heading).
measured: >-
  commit cefb253 on a 2-core x86_64 machine, alone on it; the re-simulations re-run with --resimulate on the kept
  deployments
commands:
  - "t2e sim reality --random 2 | grep -v '^people\\|^reflective\\|^world_seed' > random_2_robot.yaml"
  - "t2e validate --campaign --reality random_2_robot.yaml --calibrated runs/bench_sysid_r2/fit/calibrated.yaml --episodes 1,2,3,4 --max-steps 12 --out runs/vcampaign_replayed"
  - "t2e validate --campaign --resimulate --reality random_2_robot.yaml --calibrated runs/bench_sysid_r2/fit/calibrated.yaml --episodes 1,2,3,4 --max-steps 12 --out runs/vcampaign_replayed"
notes:
  - "With the deployment's waypoints the runs stay together where the robot walks them alike: episode 1 ends 1.55 m from the goal deployed, 1.96 m (nominal) and 1.60 m (calibrated) re-simulated, nDTW between the paths 0.96 and 0.98. Asked afresh, or given the same answers alone, the runs parted at the second or third step (a point in a view lands elsewhere on the floor a few centimetres off), 4-13 m apart at the end."
  - "Not met: the NE gap is larger under the calibrated robot (1.25 m) than the nominal (0.94 m). The re-simulations pin themselves against furniture where the deployment walked on (episode 2: the calibrated re-run stuck at its third waypoint, 11 trunk dips there, all recovered; the deployed robot none), and their leg odometry drifts more (0.74-0.80 m at the end against 0.31 m deployed), so four episodes decide the table by where each re-run got stuck."
  - "The first runs of this campaign found the capture bug: over the 2 Hz camera link each view came one heading late (the view labelled 90 showed the front), so deployed agents chose among mislabelled views."
