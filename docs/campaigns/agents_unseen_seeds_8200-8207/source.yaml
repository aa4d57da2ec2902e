order: 10.55
title: "The three agents on eight more freshly generated houses (seeds 8200-8207, never run before): no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8200-8207, one episode each),
  none of them read before; faults `field`, the offline MLLM stand-in with GTA exploring open floor into new
  ground first and the map's candidates after. NavGPT, MapGPT and GTA styles without dialogue, and GTA with the
  deviation trigger and the straight-line and the geodesic oracle: 40 episodes. At eight episodes every interval
  is wide.
measured: >-
  commit ac6ab5d, 2 workers on a 2-core machine, alone on it: 24 episodes (no dialogue) in 16.5 minutes, 16 (GTA
  with dialogue) in 9 minutes
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8200 --out runs/houses8200
  - t2e eval --out runs/h8200_none --data runs/houses8200/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/h8200_dev --data runs/houses8200/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/h8200_none runs/h8200_dev --out docs/campaigns/agents_unseen_seeds_8200-8207
notes:
  - "Without dialogue: GTA 3/8 (SR 0.375, NE 5.52 m, SPL 0.174), NavGPT 3/8 (NE 7.27 m, SPL 0.131), MapGPT 2/8 (NE 6.21 m, SPL 0.140). GTA's SR of at least 30 % is met here; it beats MapGPT and ties NavGPT on SR (best NE and SPL of the three), so 'beats the other two' is met against one of them only."
  - "T2E + GTA: 6/8 with either oracle (+37.5 SR points over GTA, paired), NE 5.52 -> 2.27 m (straight-line) and 1.86 m (geodesic), at 3.00 and 5.12 questions an episode, Rate 22.2 % and 29.3 % of steps (the paper's Deviation row: 2.79, 15.0 %)."
  - "Falls: NavGPT 4 without dialogue (one episode), GTA with the straight-line oracle 11 (one episode, house 8201), every one recovered; no episode ended fallen."
  - "The same rule on the houses it was worked out on: seeds 8100-8107 GTA 0/8 -> 3/8 (NE 8.31 -> 6.55 m), seeds 7300-7305 1/6 -> 1/6, val_unseen held-out 61-96 (every fifth) 4/8 -> 4/8; those runs are in runs/ only."
