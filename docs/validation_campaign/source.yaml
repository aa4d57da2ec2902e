order: 41
title: "A validation campaign: deployed on a reality, re-simulated nominal and calibrated"
setting: >-
  `t2e validate --campaign` on the robot of reality `random:2` (its robot values alone, without the world keys it draws: `t2e sim reality --random 2` less `people`, `reflective`, `world_seed`): per episode, `t2e sim serve --episode ID --reality random_2_robot.yaml`
  (camera at 2 Hz, lockstep up to 0.1 s), the bridge's ground truth recorded as a motion-capture system would,
  `t2e deploy` with the episode's instruction and its goal in the start frame (deviation trigger, oracle hints
  from the deployment's estimate, offline MLLM, leg odometry, at most 12 steps); then the episode re-run in
  simulation with the deployment's configuration and the nominal, then the calibrated robot (the calibrated.yaml
  of the `t2e bench sysid --reality random:2` run above). The same with the world keys: the next section. Two episodes: a closed loop through an MLLM is chaotic,
  so one episode's predicted and measured runs part ways at the first different waypoint; the table says how
  far apart they end, not how well the model predicts the robot.
measured: >-
  the commit of this page on a 2-core x86_64 machine, beside a campaign at the lowest priority
commands:
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2"
  - "t2e sim reality --random 2 | grep -v '^people\\|^reflective\\|^world_seed' > random_2_robot.yaml"
  - "t2e validate --campaign --reality random_2_robot.yaml --calibrated runs/bench_sysid_r2/fit/calibrated.yaml --episodes 1,2 --max-steps 12 --out runs/vcampaign"
