order: 10.45
title: "The three agents on eight more freshly generated houses (seeds 8400-8407, never run before), the final code of the GTA changes: no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8400-8407, one episode each),
  none of them read before, run on code no longer changed after them; faults `field`, the offline MLLM stand-in.
  GTA explores open floor into new ground first and the map's candidates after, and walks back to a goal object its
  map has placed. NavGPT, MapGPT and GTA styles without dialogue, and GTA with the deviation trigger and the
  straight-line and the geodesic oracle: 40 episodes. At eight episodes every interval is wide.
measured: >-
  commit 679a71e, 2 workers on a 2-core machine, alone on it: 24 episodes (no dialogue) in 18 minutes, 16 (GTA with
  dialogue) in 9 minutes
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8400 --out runs/houses8400
  - t2e eval --out runs/h8400_none --data runs/houses8400/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/h8400_dev --data runs/houses8400/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/h8400_none runs/h8400_dev --out docs/campaigns/agents_unseen_seeds_8400-8407
notes:
  - "Without dialogue: GTA 2/8 (NE 5.30 m, the lowest of the three; SPL 0.095), NavGPT 3/8 (NE 7.33 m), MapGPT 1/8 (NE 7.87 m). GTA's goals (SR of at least 30 %, beating the other two) are not met on these seeds: it beats MapGPT and falls one episode short of NavGPT."
  - "T2E + GTA: 6/8 with the straight-line oracle (+50 SR points over GTA, paired), 5/8 with the geodesic one (+37.5), NE 5.30 -> 2.32 m and 2.48 m, at 2.12 and 2.75 questions an episode, Rate 16.1 % and 18.5 % of steps (the paper's Deviation row: 2.79, 15.0 %)."
  - "The map's objects sent GTA back to a goal object in one episode (house 8406, not reached). Falls: MapGPT 1 without dialogue, GTA 1 with the geodesic oracle, both recovered; no episode ended fallen."
  - "Over the three fresh sets run this way (8200-8207 with the exploration rule only, 8300-8307 and 8400-8407 with both changes), GTA without dialogue reaches 6/24 (25 %), NavGPT 9/24, MapGPT 5/24; T2E + GTA 18/24 (straight-line) and 19/24 (geodesic)."
