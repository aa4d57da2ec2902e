order: 10.4
title: "The three agents on eight freshly generated houses (seeds 8500-8507, never run before), GTA reading its room by the furniture the instruction names: no dialogue"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 8500-8507, one episode each),
  none of them read before; faults `field`, the offline MLLM stand-in. GTA keeps every object its map's lists have
  shown it and treats a goal-named object more than 4 m from the furniture the instruction names its room by as a
  look-alike (docs/mllm.md). NavGPT, MapGPT and GTA styles without dialogue: 24 episodes. At eight episodes every
  interval is wide.
measured: >-
  commit 0755cbb, 2 workers on a 2-core machine (a one-minute test run beside it at the start): 24 episodes in
  25 minutes
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 8500 --out runs/houses8500
  - t2e eval --out runs/h8500_none --data runs/houses8500/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e report runs/h8500_none --out docs/campaigns/agents_unseen_seeds_8500-8507
notes:
  - "Without dialogue: GTA 4/8 (SR 0.500, NE 4.58 m, SPL 0.211), NavGPT 2/8 (NE 7.14 m), MapGPT 2/8 (NE 6.61 m). On this set GTA reaches the goal's SR of at least 30 % and beats the other two; at eight episodes the intervals overlap ([0.125, 0.875] against [0.000, 0.625])."
  - "The look-alike rule fired in one GTA episode (house 8505, a success). Falls: GTA 3, every one recovered; no episode ended fallen."
  - "On the houses it was worked out on (8300-8307, seen before), episodes 1, 2, 6 and 8: 2 successes before and after; episode 2 became a success (NE 8.56 -> 0.54 m), episode 6 came closer (7.16 -> 2.57 m, still not a success), episode 1 stayed a success (NE 0.45 -> 2.61 m); those runs are in runs/ only."
  - "NavGPT and MapGPT are unchanged by the rule (it reads the GTA map); with dialogue it acts only until the guide's first hint. T2E + GTA was not run on these houses."
