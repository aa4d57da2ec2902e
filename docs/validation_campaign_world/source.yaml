order: 42
title: "A validation campaign on a reality with persons, glass doors and mirrors"
setting: >-
  As the campaign above, on reality `random:2` whole: its robot values plus the world keys it draws for a house
  (`people: 2`, `reflective: true`): persons walking seeded tours who bump the robot, glass door leaves the depth
  camera sees through, mirrors whose depth returns the reflected scene. The deployed robot meets them, the
  re-simulations do not. Measured as it came out: the deployed robot fell in both episodes within its first two
  steps (a roll past 46 degrees); the cause is not found yet (without the world keys it did not fall).
measured: >-
  the commit of this page on a 2-core x86_64 machine, beside a campaign at the lowest priority
commands:
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2"
  - "t2e validate --campaign --reality random:2 --calibrated runs/bench_sysid_r2/fit/calibrated.yaml --episodes 1,2 --max-steps 12 --out runs/vcampaign_world"
