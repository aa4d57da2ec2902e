order: 38
title: "Identification with the actuator lag modelled, in three passes"
setting: >-
  `t2e bench sysid` (reality served over CycloneDDS on loopback, 60 s floor plan fitted, a held-out log of another
  length replayed), with the actuator lag in the replay and fitted (as the share of the last tick's torque left,
  reported in seconds), the fit in three passes (every third window from the inferred starts, the same windows from
  starts refined under that estimate, all windows from starts refined under the second), intervals on a
  central-difference Jacobian at the estimate. Each run re-fitted the logs collected for the earlier sections
  (`--out` on a folder that holds both logs fits them again), so the sections differ by the fit alone.
measured: >-
  commit 4b11753 on a 2-core x86_64 machine (CPU only), each fit alone on it (random_77.json: commit d58c1ec); random_61.json on that code less the
  workers' sharing of the main process's refined replays (the same estimates, more wall time)
commands:
  - "t2e bench sysid --json --reality random:77 --out runs/bench_sysid_r77   # a new reality: collected, then fitted"
  - "t2e bench sysid --json --reality random:61 --out runs/bench_sysid_r61"
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2"
  - "t2e bench sysid --json --reality nominal.yaml --out runs/bench_sysid_nominal   # an empty file: the nominal robot"
notes:
  - "random:77 is a reality not looked at before (a 1.33 kg payload, a 0.24 ms lag), collected for this section from separate processes over DDS: coverage 0.84, every strength within 0.014 %, the payload within 1 g, the lag fitted at 0 (interval up to 0.42 ms, holding the truth); fit 427 s; held-out RMSE ratio 0.145."
  - "Coverage: random:2 0.96 (0.875 before the lag), random:61 0.80 (0.625), nominal 0.88 (0.875); every estimate within its goal (16/16). random:2's damping -1.47 % -> -0.05 %, random:61's -0.43 % -> -0.02 %; the lag itself 0.985 ms for 0.99 and 0.677 ms for 0.67 (intervals a few microseconds wide: both miss)."
  - "The nominal robot still does not identify as nominal: damping -1.39 %, armature -1.24 %, foot friction +0.12 % miss their intervals; its fitted lag is 0 (interval up to 0.23 ms)."
  - "Fits 448 s (nominal) and 540 s (random:2) with shared replays; random:61 645 s before the sharing (over the 600 s goal; not re-measured after it). The three passes cost about 100 s more than two."
  - "With two passes the lag made random:61 worse (coverage 0.56: a strength 0.16 % and the payload 6 % off): the first pass's estimate was too far off to refine the starts under; starts refined under the truth gave 0.05 % and 1 % on every third window, hence the middle pass. The optimiser's step tolerance (xtol 1e-8 -> 1e-6) moved random:61's coverage from 0.68 to 0.80 at the same wall time: at this level the misses are within the optimiser's last steps."
