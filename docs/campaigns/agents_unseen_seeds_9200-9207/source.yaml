order: 10.32
title: "The three agents on eight more freshly generated houses (seeds 9200-9207, never run before), with the stuck walk's back-off and the GTA path's room from jambs: no dialogue, and GTA with the deviation trigger"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 9200-9207, one episode each),
  none of them read before, run once; faults `field`, the offline MLLM stand-in. NavGPT, MapGPT and GTA styles
  without dialogue, and GTA with the deviation trigger and the straight-line and the geodesic oracle: 40
  episodes. At eight episodes every interval is wide.
measured: >-
  commit 8d32731, 2 workers on a 2-core machine, alone on it: 24 episodes (no dialogue) in 13 min 46 s, 16 (GTA
  with dialogue) in 9 min 10 s
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 9200 --out runs/houses9200
  - t2e eval --out runs/eval9200_none --data runs/houses9200/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/eval9200_t2e --data runs/houses9200/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e eval --out runs/eval9200_geo2 --data runs/houses9200/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --set dialogue.oracle=geodesic   # at commit 5d03402, the notes' last line
  - t2e report runs/eval9200_none runs/eval9200_t2e --out docs/campaigns/agents_unseen_seeds_9200-9207
notes:
  - "Without dialogue: GTA 3/8 (SR 37.5 %, NE 4.73 m), NavGPT 5/8 (2.47 m), MapGPT 3/8 (5.72 m): GTA is over the 30 % asked and ties MapGPT, but NavGPT beats both here. Of GTA's five failures three ran to the step limit (episode 2 2.26 m from the goal without stopping; episode 3 held by the safety stop in 19 of its 25 steps), episode 1 stopped at its last step 4.29 m off and episode 4 after 11 steps 13.1 m off. One of GTA's 156 walks stalled (one of NavGPT's 120 and MapGPT's 140)."
  - "T2E + GTA: 7/8 with the straight-line oracle (+50 SR points, paired) at 3.00 questions an episode and a Rate of 20.8 % of steps; 4/8 with the geodesic one (+12.5) at 5.50 and 27.1 %: its four failures ran to the step limit 3.9-7.0 m off asking 6-11 times. With the straight-line oracle six of the seven successes asked exactly twice, on two steps in a row: the deviation trigger's second window still holds the step at which it first fired. The straight-line oracle meets the +15 goal and Count (3.00, the bound), not Rate; the geodesic one neither."
  - "No episode ran to the step limit within 1 m of the goal. Falls: one for GTA and two for NavGPT without dialogue, one for GTA with the straight-line oracle and two with the geodesic one; every one recovered, no episode ended fallen."
  - "At commit 5d03402 (the stand-in on a stretch the geodesic guide told takes the way as open and no door past its end as on it), T2E + GTA with the geodesic oracle: 6/8 (+37.5; NE 0.98 m) at 4.00 questions and 24.0 %; its episode 5 then ran to the step limit 0.53 m from the goal: told at step 21 that the goal was 1.2 m along the way (not 'very close'), it explored instead and never stopped (`runs/eval9200_geo2`; the table above is the run at 8d32731)."
