order: 10.32
title: "The three agents on eight more freshly generated houses (seeds 8800-8807, never run before), the stand-in's rules for rooms of the wrong kind: no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8800-8807, one episode each),
  none of them read before, run once on the code of the seeds 8700-8707 run and three more rules of the stand-in
  (docs/mllm.md): a door on the way past the place of the door it walked toward is another one, a goal-named
  object among another kind of room's marks is a look-alike, and out of a room of the wrong kind it goes on the way
  it walked before going in; faults `field`, the offline MLLM stand-in. NavGPT, MapGPT and GTA styles without
  dialogue, and GTA with the deviation trigger and the straight-line and the geodesic oracle: 40 episodes. At
  eight episodes every interval is wide.
measured: >-
  commit 4a3a33c, 2 workers on a 2-core machine, with light test runs beside them for part of the time: 24
  episodes (no dialogue) in about 32 minutes, 16 (GTA with dialogue) in about 14
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8800 --out runs/houses8800
  - t2e eval --out runs/h8800_none --data runs/houses8800/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/h8800_dev --data runs/houses8800/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/h8800_none runs/h8800_dev --out docs/campaigns/agents_unseen_seeds_8800-8807
notes:
  - "Without dialogue: GTA 3/8 (SR 37.5 %, NE 5.71 m), NavGPT 4/8 (NE 5.35 m), MapGPT 4/8 (NE 6.67 m). GTA reaches the 30 % goal but does not beat the other two here. The styles solve different episodes: GTA 2, 4 and 8 (2 and 4 no other style), NavGPT 3, 5, 6 and 8, MapGPT 3, 6, 7 and 8. All three stopped at a counter in the room beside the goal's in episode 1."
  - "T2E + GTA: 6/8 with the straight-line oracle and 6/8 with the geodesic one, +37.5 SR points over GTA (paired) both ways, NE 5.71 -> 2.50 and 2.32 m, at 3.38 and 3.62 questions an episode, Rate 20.3 % and 23.9 % of steps (the paper's Deviation row: 2.79, 15.0 %): the Count and Rate goals are not met."
  - "No episode ran to the step limit within 1 m of the goal. Falls: one for GTA and one for MapGPT without dialogue, three for GTA with the geodesic oracle; every one recovered, no episode ended fallen."
  - "The current code does not keep counting a door on the way past its own as another one: with it the quick-start episode is no longer rescued (CHANGELOG.md). These figures are those of the commit named above."
