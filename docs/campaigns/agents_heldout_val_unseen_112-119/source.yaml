order: 10.5
title: "The three agents on eight more held-out houses (val_unseen 112-119): no dialogue, and GTA with the deviation trigger"
setting: >-
  One episode in each of val_unseen's houses 112-119 (episodes 61, 66, 71, 76, 81, 86, 91, 96), none of them read
  before this run, with the stand-in that remembers where it saw the goal object (its GTA mode explores toward it
  once it is out of sight); faults `field`, the offline MLLM stand-in. NavGPT, MapGPT and GTA styles without dialogue,
  and GTA with the deviation trigger and the straight-line and the geodesic oracle: 40 episodes. At eight episodes
  every interval is wide.
measured: >-
  commit 7bf0b51, 2 workers on a 2-core machine, alone on it: 24 episodes (no dialogue) in 11 min 45 s, 16 (GTA with
  dialogue) in 7 min 52 s
commands:
  - t2e eval --out runs/heldout8b_none --data val_unseen --episodes 61,66,71,76,81,86,91,96 --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/heldout8b_dev --data val_unseen --episodes 61,66,71,76,81,86,91,96 --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/heldout8b_none runs/heldout8b_dev --out docs/campaigns/agents_heldout_val_unseen_112-119
notes:
  - "Without dialogue: GTA 4/8 (SR 50 %), NavGPT 3/8, MapGPT 5/8. GTA's SR is over the 30 % asked and beats NavGPT's, not MapGPT's."
  - "T2E + GTA: 7/8 with either oracle (+37.5 SR points over GTA, paired), NE 5.32 -> 2.41 m (straight-line) and 1.78 m (geodesic), at 3.25 and 2.88 questions an episode, Rate 15.3 % and 13.4 % of steps (the paper's Deviation row: 2.79, 15.0 %)."
  - "Falls: 8 in all (GTA with dialogue 1 and 3, GTA 2 and MapGPT 2 without), every one recovered; no episode ended fallen."
  - "Throughput: 40 episodes in 19.6 minutes with two workers, 29 s an episode: about 49 minutes per 100 (goal: 25)."
