order: 10.35
title: "The three agents on eight more freshly generated houses (seeds 8600-8607, never run before): no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8600-8607, one episode each),
  none of them read before, run once on the code of the look-alike rule (docs/mllm.md), unchanged since; faults
  `field`, the offline MLLM stand-in. NavGPT, MapGPT and GTA styles without dialogue, and GTA with the deviation
  trigger and the straight-line and the geodesic oracle: 40 episodes. At eight episodes every interval is wide.
measured: >-
  commit 48a49d8, 2 workers on a 2-core machine, with test runs beside them for part of the time: 24 episodes (no
  dialogue) in about 40 minutes, 16 (GTA with dialogue) in about 14
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8600 --out runs/houses8600
  - t2e eval --out runs/h8600_none --data runs/houses8600/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/h8600_dev --data runs/houses8600/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/h8600_none runs/h8600_dev --out docs/campaigns/agents_unseen_seeds_8600-8607
notes:
  - "Without dialogue: GTA 0/8 (NE 8.57 m), NavGPT 2/8 (NE 9.02 m), MapGPT 0/8 (NE 9.17 m). GTA's goals (SR of at least 30 %, beating the other two) are not met on these seeds. Six GTA episodes ran to the 25-step limit, lost; two stopped early at a plant of the goal's name 10.9 and 15.2 m from the goal (the look-alike rule did not fire: it needs the furniture the instruction names the room by to have been seen)."
  - "T2E + GTA: 5/8 with the straight-line oracle (+62.5 SR points over GTA, paired), 6/8 with the geodesic one (+75), NE 8.57 -> 3.42 m and 2.45 m, at 3.88 and 2.88 questions an episode, Rate 21.7 % and 19.5 % of steps (the paper's Deviation row: 2.79, 15.0 %)."
  - "Falls: 3 for GTA, 2 for NavGPT and 3 for MapGPT without dialogue, 1 for GTA with the straight-line oracle; every one recovered, no episode ended fallen."
