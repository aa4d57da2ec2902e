order: 41
title: "Identification with each tick's command read from the torque reports"
setting: >-
  `t2e bench sysid` as above, with the fit replaying each tick under the command the motor boards report they
  applied (`align_commands`) and the command latency measured from that alignment instead of fitted. The
  `random:2` run collected new logs (another collection than the section above's) and was fitted twice: first
  with a constant fitted latency (coverage 0.583, the latency 0.00471 against 4 ms, damping 0.3829 against 0.402,
  armature 0.03505 against 0.0369), then, as here, aligned.
measured: >-
  the commit of this page on a 2-core x86_64 machine (CPU only), alone on it; one JSON file per run
commands:
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2"
  - "t2e bench sysid --json --reality random:3 --out runs/bench_sysid_r3"
  - "t2e bench sysid --json --reality random:23 --out runs/bench_sysid_r23   # a reality not looked at before"
  - "t2e bench sysid --json --reality nominal.yaml --out runs/bench_sysid_nominal   # an empty file: the nominal robot"
notes:
  - "On the same logs, alignment moved damping from 4.7 % to 1.8 % low and armature from 5.0 % to 1.3 % low, and the latency to the truth; the intervals narrowed with the errors, so the coverage stayed at 0.583."
  - "The nominal robot: damping 1.1 % low (5 % before), frictionloss and foot friction now inside their intervals, the latency exactly 0; the armature's interval came out with zero width from the optimiser's last Jacobian. A Jacobian taken afresh at the estimate (steps of 1e-5 of each box) shows why: six motor-strength columns are 300 times the others, a single foot force jumping by about 20 N for a 1e-5 change of strength (a contact that opens or closes at one tick: MuJoCo's contact force does not start from zero). Finite differences across such jumps make the intervals unreliable; on that Jacobian the armature misses the nominal by 6.5 half-widths."
