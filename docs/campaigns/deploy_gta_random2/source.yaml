order: 12
title: "The deploy-side table: GTA and T2E + GTA over t2e deploy against a reality bridge"
setting: >-
  Deployment campaigns (`t2e validate --campaign` without `--calibrated`): the built-in episodes 1-4, each driven by
  `t2e deploy` (GTA-style agent, offline MLLM stand-in, leg odometry, camera at 2 Hz, at most 12 steps) against
  `t2e sim serve --episode ID --reality random_2_robot.yaml` (random:2's robot values: motors 0.86-1.09 of nominal,
  4 ms latency, a 1 ms lag, twice the damping, a 0.15 kg payload), without dialogue and with the deviation trigger
  (oracle hints from the deployment's own estimate, straight-line oracle); the path measured by the bridge's ground
  truth, the VLN-CE metrics (NE geodesic) computed from it and the house's geodesic map as for a simulated episode.
measured: >-
  commit 5e6549e's working tree (the stand-in's memory of where it saw the goal object in), on a 2-core x86_64
  machine, each deployment alone on it: 4 episodes without dialogue in 7 min 50 s, 4 with the trigger in 8 min 40 s
commands:
  - "t2e sim reality --random 2 | grep -v '^people\\|^reflective\\|^world_seed' > random_2_robot.yaml"
  - "t2e validate --campaign --reality random_2_robot.yaml --agent gta --trigger none --episodes 1,2,3,4 --max-steps 12 --out runs/deploy_gta_none"
  - "t2e validate --campaign --reality random_2_robot.yaml --agent gta --trigger deviation --episodes 1,2,3,4 --max-steps 12 --out runs/deploy_gta_dev"
  - "t2e report runs/deploy_gta_none runs/deploy_gta_dev --out docs/campaigns/deploy_gta_random2"
notes:
  - "Deployed, GTA reaches 1/4 without dialogue and 3/4 with the deviation trigger (geodesic NE 4.09 -> 2.82 m, 1.5 questions an episode, Rate 12.9 % of steps); no fall on the bridge's truth. The paper's real-Go2 trials: GTA 40 -> 62 SR with T2E. Four episodes: every interval is wide."
