order: 14
title: "The periodic-k study on four held-out houses (val_unseen episodes 21, 26, 31, 36): NavGPT and GTA styles"
setting: >-
  `t2e eval --grid configs/periodic_k.yaml`: the periodic trigger asking every k steps (k in 1, 3, 5, 7, 10), for the
  NavGPT and GTA styles, the straight-line oracle, offline MLLM stand-in, faults `field`, one episode in each of
  val_unseen's houses 104-107 (none read while the stand-in's rules were written): 40 episodes. The figure draws
  SR with 95 % Wilson intervals; at four episodes per point they span about 50 points.
measured: >-
  commit cf88997, 2 workers on a 2-core machine, alone on it (40 episodes in 15 min 23 s)
commands:
  - t2e eval --out runs/periodic_k4 --data val_unseen --episodes 21,26,31,36 --faults field --grid configs/periodic_k.yaml --workers 2
  - t2e report runs/periodic_k4 --out docs/campaigns/periodic_k_heldout_4
notes:
  - "NavGPT: SR 4/4 at k = 1 (10.5 questions per episode), 3/4 at k = 3, 5, 7 and 10 (NE 0.47, 1.36, 2.12, 1.74, 1.99 m)."
  - "GTA: 3/4 at k = 1, 4/4 at k = 3, 3/4 at k = 5, 1/4 at k = 7 and 10 (NE 1.21, 0.24, 2.43, 4.27, 3.49 m): its best at k = 3 with fewer at both ends, the shape the paper reports for its strong agent (best at k = 5 there), but four episodes per point cannot tell it from chance (the intervals overlap)."
  - "Falls: GTA episode 21 logged 6 falls at k = 1 and one each at k = 7 and k = 10, all recovered; no episode ended fallen."
