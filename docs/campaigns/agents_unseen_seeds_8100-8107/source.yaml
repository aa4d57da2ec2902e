order: 10.6
title: "The three agents on eight freshly generated houses (seeds 8100-8107, never run before): no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8100-8107, one episode each),
  none of them read before; faults `field`, the offline MLLM stand-in with the GTA map refusing blocked points.
  NavGPT, MapGPT and GTA styles without dialogue, and GTA with the deviation trigger and the straight-line and the
  geodesic oracle: 40 episodes. At eight episodes every interval is wide.
measured: >-
  commit 17c08bb, 2 workers on a 2-core machine, alone on it: 24 episodes (no dialogue) in about 16 minutes, 16 (GTA
  with dialogue) in about 12 minutes
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8100 --out runs/houses8100
  - t2e eval --out runs/h8100_none --data runs/houses8100/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/h8100_dev --data runs/houses8100/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/h8100_none runs/h8100_dev --out docs/campaigns/agents_unseen_seeds_8100-8107
notes:
  - "Without dialogue: GTA 0/8, NavGPT 3/8, MapGPT 5/8. GTA's goals (SR of at least 30 %, beating the other two) are not met on these seeds, though GTA reaches 3/8 and 4/8 on the shipped held-out houses (val_unseen 104-111, 112-119). GTA passes within 3 m of the goal in 5 of 8 episodes (OSR 0.625) but runs 7 of 8 to the step limit, looking for the instruction's door (nDTW 0.009)."
  - "T2E + GTA: 6/8 with either oracle (+75 SR points over GTA, paired), NE 8.31 -> 1.13 m (straight-line) and 1.01 m (geodesic), at 4.38 and 5.12 questions an episode, Rate 24.6 % and 28.5 % of steps (the paper's Deviation row: 2.79, 15.0 %)."
  - "Falls: GTA 3, NavGPT 4 and MapGPT 1 without dialogue, 1 with each oracle, every one recovered; no episode ended fallen."
  - "On last stop's six fresh houses (seeds 7300-7305) the blocked-point refusal took GTA from 0/6 to 1/6 (NE 10.28 -> 6.84 m) and left the shipped houses 112-119 at 4/8 (NE 5.32 -> 5.04 m); those runs are in runs/ only."
  - "Later, with GTA exploring open floor into new ground first and the map's candidates after (the rule of commit 5197c8e, run just before it was committed), GTA without dialogue reaches 3/8 on these houses (NE 6.55 m, OSR 0.625): `t2e eval --out runs/s39_A_h8100 --data runs/houses8100/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta`. The tables above are the earlier code's."
