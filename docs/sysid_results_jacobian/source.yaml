order: 39
title: "Identification intervals on a Jacobian taken afresh at the estimate"
setting: >-
  `t2e bench sysid` as in the section below (refined starts, two passes), with the intervals computed on a
  central-difference Jacobian at the estimate (steps of a thousandth of each parameter's box) instead of the
  optimiser's last one. `random:61` is a reality not looked at before: its logs were collected for this section
  (first fitted with the optimiser's Jacobian: coverage 0.292), then fitted again; the nominal robot re-fits the logs
  of the sections below.
measured: >-
  commit b6eef82 on a 2-core x86_64 machine (CPU only), alone on it; one JSON file per run
commands:
  - "t2e bench sysid --json --reality random:61 --out runs/bench_sysid_r61"
  - "t2e bench sysid --json --reality nominal.yaml --out runs/bench_sysid_nominal   # an empty file: the nominal robot"
notes:
  - "random:61: coverage 0.292 from the optimiser's Jacobian (several motor-strength intervals 1e-6 wide), 0.625 from the fresh one; the estimates are the same (every strength within 0.03 %, damping -0.43 %, payload -0.94 %, the payload's x offset 13 % off)."
  - "Nominal robot: coverage 0.75 -> 0.875; all twelve strength intervals hold 1.0 now, damping (-1.47 %), armature (-1.27 %) and foot friction (+0.09 %) still miss: it does not yet identify as nominal."
  - "Fits 494 s and 428 s (the fresh Jacobian is 40 replays, about 35 s)."
