order: 10.31
title: "The three agents on eight more freshly generated houses (seeds 8900-8907, never run before), the stand-in's hallway and map-door rules: no dialogue"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8900-8907, one episode each),
  none of them read before, run once on the code of the seeds 8800-8807 run and two more rules of the stand-in:
  walking on down a hallway the way it walked when the robot faces back along it, and GTA taking the map's
  opening toward a door whose point beyond the map refused; faults `field`, the offline MLLM stand-in. NavGPT,
  MapGPT and GTA styles without dialogue: 24 episodes. At eight episodes every interval is wide.
measured: >-
  commit fe73f75, 2 workers on a 2-core machine, with test runs and single episodes beside them for most of the
  time: 24 episodes in about 45 minutes
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8900 --out runs/houses8900
  - t2e eval --out runs/h8900_none --data runs/houses8900/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e report runs/h8900_none --out docs/campaigns/agents_unseen_seeds_8900-8907
notes:
  - "Without dialogue: GTA 2/8 (SR 25 %, NE 6.99 m), NavGPT 2/8 (NE 5.63 m), MapGPT 2/8 (NE 7.33 m): GTA's goals (SR of at least 30 %, beating the other two) are not met on these houses. GTA solved episodes 6 and 8, NavGPT 4 and 5, MapGPT 2 and 5."
  - "Over the three fresh sets of this code's rules (8700-8907): GTA 8/24, NavGPT 8/24, MapGPT 9/24."
  - "Falls: one for NavGPT and three for MapGPT, all recovered; none for GTA; no episode ended fallen."
  - "The current code does not keep the door rule of the 8800 run nor the hallway rule of this one: with them the quick-start episode is no longer rescued (CHANGELOG.md). These figures are those of the commit named above."
