order: 10.30
title: "The three agents on eight more freshly generated houses (seeds 9000-9007, never run before), the current stand-in: no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 9000-9007, one episode each),
  none of them read before, run once on the stand-in's current rules (docs/mllm.md; the 8800 and 8900 runs had
  two more rules, since taken out); faults `field`, the offline MLLM stand-in. NavGPT, MapGPT and GTA styles
  without dialogue, and GTA with the deviation trigger and the straight-line and the geodesic oracle: 40
  episodes. At eight episodes every interval is wide.
measured: >-
  commit 6440c40 (the stand-in as at 7191784), 2 workers on a 2-core machine, with an identification fit beside
  them for part of the time: 24 episodes (no dialogue) in 18 minutes, 16 (GTA with dialogue) in 7
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 9000 --out runs/houses9000
  - t2e eval --out runs/eval9000_none --data runs/houses9000/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/eval9000_t2e --data runs/houses9000/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/eval9000_none runs/eval9000_t2e --out docs/campaigns/agents_unseen_seeds_9000-9007
notes:
  - "Without dialogue: GTA 6/8 (SR 75 %, NE 1.91 m), NavGPT 3/8 (NE 6.68 m), MapGPT 3/8 (NE 5.74 m): GTA beats both here, solving every episode they solve (3, 4, 8) and 1, 6 and 7 besides. Its two failures are stops: episode 2 after 5 steps 5.96 m from the goal, episode 5 after 14 steps 4.60 m off."
  - "T2E + GTA: 7/8 with the straight-line oracle (+12.5 SR points, paired; episode 5 rescued) at 1.25 questions an episode and a Rate of 10.4 % of steps; 6/8 with the geodesic one (+0: episode 5 rescued, episode 1 lost: it asked 9 times and ran to the step limit 5.19 m off, where GTA alone reached the goal) at 2.75 questions and 15.3 %. The straight-line oracle meets the Count and Rate goals here (the paper's Deviation row: 2.79, 15.0 %); the geodesic one meets Count, not Rate. Neither gain reaches the goals (+15, +20): with GTA at 6/8 the most either could add is +25."
  - "Episode 2 is lost in all five conditions by a stop far from the goal (NavGPT and MapGPT run to the step limit there): a stop is no trigger, so the deviation trigger never asks in it."
  - "No episode ran to the step limit within 1 m of the goal. Falls: one each for GTA (episode 6) and MapGPT (episode 1) without dialogue, two for NavGPT (episode 1), one for GTA with the geodesic oracle (episode 1); every one recovered, no episode ended fallen."
