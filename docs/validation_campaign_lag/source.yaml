order: 40.6
title: "The validation campaign under the lag-aware fit, and the deployment's own repeatability"
setting: >-
  The four deployments of the section above (`random:2`'s robot values, episodes 1-4, at most 12 steps) re-simulated
  again (`--resimulate`) under the nominal robot and under the calibrated.yaml of the lag-aware `random:2` fit
  (its estimates within 0.1 % of the truth but the lag's), with the measured falls now counted on the bridge's truth
  by the simulator's own rule and a repeated move that begins more than 0.5 m off its recorded start walked from
  where the robot is. Then the same four deployments run a second time on the same reality (`t2e validate
  --campaign` without `--calibrated`: deployed and measured only), asking the MLLM stand-in afresh: how far a
  deployment lands from itself.
measured: >-
  commit f38bc5f (the re-simulations; the first deployments cefb253), the second deployments 5a8be43 (ep 1) and 5e6549e's
  working tree (eps 2-4: the stand-in change there is GTA-only), on a 2-core x86_64 machine, each campaign
  alone on it
commands:
  - "t2e validate --campaign --resimulate --reality random_2_robot.yaml --calibrated runs/bench_sysid_r2/fit/calibrated.yaml --episodes 1,2,3,4 --max-steps 12 --out runs/vcampaign_lag   # campaign.json (a copy of runs/vcampaign_replayed's deployments)"
  - "t2e validate --campaign --reality random_2_robot.yaml --episodes 1,2,3,4 --max-steps 12 --out runs/deploy_repeat   # repeat.json compares it with the first deployments"
notes:
  - "NE is geodesic on both sides (the measured one from the bridge's truth and the house's map, as a simulated episode's). Re-simulated NE gap: nominal 0.32 m, calibrated 0.48 m (measured NE 3.88 m): the calibrated robot does not predict the deployments' NE better. The odometry drift it predicts is nearer (gap 0.15 m against 0.20 m); the falls, counted alike on both sides: measured 0.25 an episode, nominal 1.0, calibrated 1.25."
  - "The same deployments run twice end 1.65 m apart on average in NE (0.55, 3.36, 0.03 and 2.68 m): farther from each other than either re-simulation is from them. At four episodes the NE gap cannot tell the two robots apart; the goal (a smaller NE gap after calibration) is not met here."
