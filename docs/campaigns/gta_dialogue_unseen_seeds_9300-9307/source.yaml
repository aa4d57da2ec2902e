order: 10.33
title: "T2E + GTA on eight more freshly generated houses (seeds 9300-9307, never run before): GTA alone, and with the deviation trigger and either oracle"
setting: >-
  Eight houses generated for this run by `t2e data build` (r2r-like preset, seeds 9300-9307, one episode each),
  none of them read before, run once on the code with the stuck walk's back-off, the GTA path's room from jambs
  and the stand-in's rule for a stretch the geodesic guide tells; faults `field`, the offline MLLM stand-in. GTA
  without dialogue, and with the deviation trigger and the straight-line and the geodesic oracle: 24 episodes
  (NavGPT and MapGPT were not run here). At eight episodes every interval is wide.
measured: >-
  commit 5d03402, 2 workers on a 2-core machine, alone on it: 8 episodes (no dialogue) in 3 min 49 s, 16 (with
  dialogue) in 6 min 39 s
commands:
  - t2e data build --preset r2r-like --scenes 8 --episodes 8 --first-seed 9300 --out runs/houses9300
  - t2e eval --out runs/eval9300_none --data runs/houses9300/val_unseen.json.gz --faults field --workers 2 --set dialogue.trigger=none --set navigation.agent=gta
  - t2e eval --out runs/eval9300_t2e --data runs/houses9300/val_unseen.json.gz --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/eval9300_none runs/eval9300_t2e --out docs/campaigns/gta_dialogue_unseen_seeds_9300-9307
notes:
  - "GTA alone: 4/8 (SR 50 %, NE 3.36 m), over the 30 % asked."
  - "T2E + GTA: 6/8 with the straight-line oracle (+25 SR points, paired: episodes 1, 2 and 6 rescued, episode 4 lost) at 3.50 questions an episode and a Rate of 22.8 %; 7/8 with the geodesic one (+37.5: episodes 1, 2 and 6 rescued, none lost) at 2.88 and 22.7 %. Both gains meet their goals (+15, +20) here; Count meets its goal with the geodesic oracle only, Rate with neither (15 %)."
  - "No episode ran to the step limit within 1 m of the goal. Falls: one in each condition; every one recovered, no episode ended fallen."
