order: 10.33
title: "The three agents on eight more freshly generated houses (seeds 8700-8707, never run before), the stand-in turning into hallways from the way through the door: no dialogue"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8700-8707, one episode each),
  none of them read before, run once on the code that turns into a hallway from the way through the door, counts a
  door farther on past its own as another one, ends the route among the marks of the instruction's room while
  going into it, and lets GTA seek a goal across the hallway by its map's frontiers (docs/mllm.md); faults
  `field`, the offline MLLM stand-in. NavGPT, MapGPT and GTA styles without dialogue: 24 episodes. At eight
  episodes every interval is wide. The same code was first run on the houses of seeds 8600-8607, where it was
  developed: there GTA went from 0/8 to 5/8 without dialogue (the same episodes, deterministic; NE 8.57 -> 3.79 m).
measured: >-
  commit 459ef21, 2 workers on a 2-core machine, with light test runs beside them for part of the time: 24
  episodes in about 27 minutes
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8700 --out runs/houses8700
  - t2e eval --out runs/h8700_none --data runs/houses8700/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e report runs/h8700_none --out docs/campaigns/agents_unseen_seeds_8700-8707
notes:
  - "Without dialogue: GTA 3/8 (SR 37.5 %, NE 5.53 m), NavGPT 2/8 (NE 8.47 m), MapGPT 3/8 (NE 6.47 m). GTA reaches the 30 % goal on these houses and beats NavGPT; it ties MapGPT on SR and has the lower NE."
  - "GTA's five failures: two ran to the step limit (in one it went back east down the hallway after leaving a kitchen it had walked into from it, heading west); three stopped: at a wardrobe in the second of two bedrooms with the same yellow bed (all three agents stopped there), at a sink in the bathroom where the instruction ends in the kitchen, and at a plant 3.87 m from the goal after losing the kitchen it had walked straight into, its hallway sentence not yet done. The way on after a wrong room, the bathroom sink and the kitchen walked into are rules added after this run, measured on seeds 8800-8807."
  - "Falls: one for NavGPT, recovered; none for GTA or MapGPT; no episode ended fallen."
  - "The current code does not keep counting a door farther on past its own as another one: with it the quick-start episode is no longer rescued (CHANGELOG.md). These figures are those of the commit named above."
