order: 42
title: "A validation campaign on a reality with persons, glass doors and mirrors"
setting: >-
  As the campaign above, on reality `random:2` whole: its robot values plus the world keys it draws for a house
  (`people: 2`, `reflective: true`): persons walking seeded tours who bump the robot, glass door leaves the depth
  camera sees through, mirrors whose depth returns the reflected scene. The deployed robot meets them, the
  re-simulations do not. Measured as it came out: neither deployed episode fell, the predicted NE is
  farther from the measured under the calibrated robot (gap 6.44 m) than under the nominal (3.92 m), the predicted
  odometry drift nearer (0.18 m against 0.27 m). Two episodes of a closed loop through the MLLM: one different
  waypoint and the runs part ways, so the NE gaps say little.
measured: >-
  the commit of this page on a 2-core x86_64 machine, alone on it (the fit of the aligned random:2 section above)
commands:
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2"
  - "t2e validate --campaign --reality random:2 --calibrated runs/bench_sysid_r2/fit/calibrated.yaml --episodes 1,2 --max-steps 12 --out runs/vcampaign_world"
notes:
  - "An earlier run of this campaign, beside a campaign at the lowest priority, had the deployed robot fall in both episodes within two steps; run alone, episode 1 walked its 12 steps. Episode 2 fell once more at step 7 while another process competed for the two cores, and walked its 12 steps when re-run alone (the row here). On two cores the bridge, the controller and the navigation need the machine to themselves: a starved controller answers late and the simulated robot, which waits at most 0.1 s a step (bridge.lockstep_wait_s), walks on stale commands."
