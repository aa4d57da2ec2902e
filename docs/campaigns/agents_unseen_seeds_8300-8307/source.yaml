order: 10.5
title: "The three agents on eight more freshly generated houses (seeds 8300-8307, never run before), with the GTA map's objects: no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8300-8307, one episode each),
  none of them read before; faults `field`, the offline MLLM stand-in. GTA explores open floor into new ground
  first and the map's candidates after, and walks back to a goal object its map has placed. NavGPT, MapGPT and GTA
  styles without dialogue, and GTA with the deviation trigger and the straight-line and the geodesic oracle: 40
  episodes. At eight episodes every interval is wide.
measured: >-
  commit 397a712, 2 workers on a 2-core machine, alone on it: 24 episodes (no dialogue) in 16 minutes, 16 (GTA with
  dialogue) in 8.5 minutes
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8300 --out runs/houses8300
  - t2e eval --out runs/h8300_none --data runs/houses8300/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/h8300_dev --data runs/houses8300/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/h8300_none runs/h8300_dev --out docs/campaigns/agents_unseen_seeds_8300-8307
notes:
  - "Without dialogue: GTA 1/8 (NE 7.96 m, OSR 0.500), NavGPT 3/8 (NE 5.80 m), MapGPT 2/8 (NE 6.42 m). GTA's goals (SR of at least 30 %, beating the other two) are not met on these seeds."
  - "The map's objects sent GTA back to a goal object in 2 of 8 episodes: house 8300 (success) and house 8305, where it walked back out of the living room to a lamp it had seen in the hallway and stopped there (NE 7.16 m): a look-alike, the goal being the living room's lamp. Four more GTA episodes stopped 4.8-15.1 m from the goal beside an object of the goal's name in sight (look-alikes)."
  - "T2E + GTA: 6/8 with the straight-line oracle (+62.5 SR points over GTA, paired), 8/8 with the geodesic one (+87.5), NE 7.96 -> 1.81 m and 0.94 m, at 5.25 and 3.12 questions an episode, Rate 31.1 % and 24.4 % of steps (the paper's Deviation row: 2.79, 15.0 %)."
  - "Falls: GTA 3 without dialogue (two episodes), 1 with the geodesic oracle, every one recovered; no episode ended fallen."
  - "The objects rule on the houses it was worked out on (without dialogue): seeds 8100-8107 GTA 3/8 -> 4/8, 7300-7305 1/6 -> 1/6, val_unseen 61-96 (every fifth) 4/8 -> 4/8; those runs are in runs/ only."
