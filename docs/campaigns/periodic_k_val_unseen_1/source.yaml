order: 13
title: "The periodic-k study on one episode (val_unseen episode 1): NavGPT and GTA styles, k in 1, 3, 5, 7, 10"
setting: >-
  `t2e eval --grid configs/periodic_k.yaml`: the periodic trigger asking every k steps, for the NavGPT and GTA
  styles, offline MLLM stand-in, faults `field`, one episode (val_unseen episode 1) per condition: a run of the
  study's machinery end to end, not a measurement of its trend (one episode per point).
measured: >-
  commit 0f8424a, 2 workers on a 2-core machine, alone on it (10 episodes in about 12 minutes)
commands:
  - t2e eval --out runs/periodic_k1 --data val_unseen --episodes 1 --faults field --grid configs/periodic_k.yaml --workers 2
  - t2e report runs/periodic_k1 --out runs/periodic_k1_report
notes:
  - "NavGPT reached the goal at no k (NE 6.9-8.7 m); GTA only at k = 7 (NE 2.96 m; 5.5-7.5 m elsewhere). Count is the trigger's schedule: 24, 8, 4, 3, 2 questions at k = 1, 3, 5, 7, 10."
  - "With one episode per point every SR is 0 or 1 and its 95 % Wilson interval spans 0-79 % or 21-100 % (the figure draws Wilson's score interval for SR: a bootstrap over one episode has no width): the figure needs more episodes per k (the paper's grid, configs/paper_grid.yaml) before its shape means anything."
