order: 10
title: "Table 1 and Table 3: the paper's trigger grid on val_unseen episodes 1-8"
setting: >-
  The grid of `configs/paper_grid.yaml` (both agents x the straight-line and the geodesic oracle x no dialogue,
  repeat, deviation, hybrid, periodic; the no-dialogue condition runs once per agent and is the baseline of both
  oracles' groups) on episodes 1-8 of the shipped `val_unseen` split, with the offline MLLM stand-in, faults
  `field` and the package defaults otherwise: 18 conditions, 144 episodes. Episodes 1-8 are development data
  (the stand-in's rules were written while looking at them); at 8 episodes every interval is wide.
measured: >-
  commit 4dabb26, 2 workers on a 2-core machine, about 75 min for the 144 episodes; the folder keeps the
  `t2e report` output (`report.json`), the grid's `grid.json` and one condition's recorded `config.yaml`
commands:
  - t2e eval --out campaigns/paper8 --data val_unseen --episodes 1,2,3,4,5,6,7,8 --faults field --grid configs/paper_grid.yaml --workers 2
  - t2e report campaigns/paper8 --out reports/paper8
notes:
  - "Episode 2 succeeds in all 18 conditions; episode 7 fails in all 18 (it stops at a look-alike after the same first steps, and no trigger fires)."
  - "Falls: 2 of the 144 episodes logged one (NavGPT, geodesic oracle, deviation and hybrid, episode 3, the same event), recovered within 0.02 s; no episode ended in a fall."
  - "The whole split (100 episodes, 1800 in the grid) is the same command without `--episodes`: about 16 hours at this pace with `--workers 2`."
