order: 10.38
title: "T2E + GTA on the houses of seeds 8500-8507: the deviation trigger with the straight-line and the geodesic oracle, against GTA alone"
setting: >-
  The eight houses of seeds 8500-8507 (r2r-like preset, one episode each), whose three-agent runs are the next
  section; nothing was changed after reading them. GTA without dialogue (run again on this code: the same metrics to
  the last digit as in that section), and GTA with the deviation trigger and the straight-line and the geodesic
  oracle; faults `field`, the offline MLLM stand-in: 24 episodes. At eight episodes every interval is wide.
measured: >-
  commit 48a49d8, 2 workers on a 2-core machine, with test runs beside them: 16 episodes with dialogue in about 35
  minutes, 8 without in about 6
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8500 --out runs/houses8500
  - t2e eval --out runs/h8500_gta_none --data runs/houses8500/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --set navigation.agent=gta
  - t2e eval --out runs/h8500_t2e --data runs/houses8500/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/h8500_gta_none runs/h8500_t2e --out docs/campaigns/gta_dialogue_unseen_seeds_8500-8507
notes:
  - "GTA alone 4/8 (NE 4.58 m). T2E + GTA with the straight-line oracle 4/8 (+0 SR points, paired; NE 4.25 m), with the geodesic one 6/8 (+25; NE 2.06 m). The straight-line goal (+15) is not met on this set; the geodesic one (+20) is."
  - "With the straight-line oracle one success became a failure (house 8505: GTA alone stops 0.54 m from the goal; with dialogue, hints through walls from step 5 on, 13 questions, the step limit 9.55 m away) and one failure a success (house 8502). In house 8501 the robot stopped at a bed 1.9 m from the guide's goal in a straight line and 9.3 m by the way round: the bed was on this side of the wall."
  - "Asking: 6.00 and 4.50 questions an episode, Rate 29.3 % and 24.1 % of steps, over the paper's Deviation row (2.79, 15.0 %); episodes that run to the step limit ask 8-13 times."
  - "Falls: 4 with the straight-line oracle, 5 with the geodesic one, every one recovered; no episode ended fallen."
