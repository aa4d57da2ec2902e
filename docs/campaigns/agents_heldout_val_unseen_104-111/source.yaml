order: 10
title: "The three agents on eight held-out houses (val_unseen 104-111): no dialogue, and GTA with the deviation trigger"
setting: >-
  One episode in each of val_unseen's houses 104-111 (episodes 21, 26, 31, 36, 41, 46, 51, 56), none of which was
  read while the stand-in's rules were written; faults `field`, the offline MLLM stand-in. NavGPT, MapGPT and GTA
  styles without dialogue (3 conditions), and GTA with the deviation trigger and the straight-line (euclidean) and
  the geodesic oracle (2 conditions): 40 episodes. At eight episodes every interval is wide. These houses ship
  with the repository (the issue's own check uses seeds that do not).
measured: >-
  commit 6a0fb32, 2 workers on a 2-core machine, alone on it: 16 episodes (GTA with dialogue) in 8 min 46 s, 24 (no
  dialogue) in 10 min 42 s
commands:
  - t2e eval --out runs/heldout8_dev --data val_unseen --episodes 21,26,31,36,41,46,51,56 --faults field --workers 2 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e eval --out runs/heldout8_none --data val_unseen --episodes 21,26,31,36,41,46,51,56 --faults field --workers 2 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e report runs/heldout8_none runs/heldout8_dev --out docs/campaigns/agents_heldout_val_unseen_104-111
notes:
  - "Without dialogue GTA, NavGPT and MapGPT each reach 3/8 (SR 37.5 %; NE 7.26, 6.23, 6.30 m): GTA's SR is over the 30 % asked but does not beat the other two."
  - "T2E + GTA: 5/8 with the straight-line oracle (+25 SR points, paired) and 6/8 with the geodesic one (+37.5), at 5.6 and 3.9 questions per episode (Rate 24 % and 20 % of steps; the paper's Deviation row: 2.79, 15.0 %)."
  - "Falls: five episodes logged one (GTA with dialogue: episode 36 with either oracle, 21 with the geodesic one; GTA and MapGPT without dialogue: episodes 21 and 31) and every one recovered; no episode ended fallen."
  - "Throughput: 40 episodes in 19.5 minutes with two workers, about 29 s an episode: a 100-episode campaign of these would take about 49 minutes (goal: 25)."
