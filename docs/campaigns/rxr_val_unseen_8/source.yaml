order: 10.7
title: "The RxR-CE-like split: the three agents and T2E + GTA on eight of its houses"
setting: >-
  One episode in each of rxr_val_unseen's houses 3000-3007 (episodes 1, 6, 11, 16, 21, 26, 31, 36: RxR-style
  instructions of 89-139 words, landmarks and turns every metre or two, 10-16 m of geodesic way), faults `field`, the
  offline MLLM stand-in, at most 25 steps; NavGPT, MapGPT and GTA styles without dialogue, and GTA with the deviation
  trigger and either oracle: 40 episodes. The paper-format Table 1 of this split carries SDTW.
measured: >-
  commit f36c04f, 2 workers on a 2-core machine, alone on it: 24 episodes (no dialogue) in 8 min 13 s, 16 (GTA with
  dialogue) in 7 min 55 s
commands:
  - t2e eval --out runs/rxr8_none --data rxr_val_unseen --faults field --workers 2 --episodes 1,6,11,16,21,26,31,36 --set dialogue.trigger=none --matrix navigation.agent=gta,navgpt,mapgpt
  - t2e eval --out runs/rxr8_dev --data rxr_val_unseen --faults field --workers 2 --episodes 1,6,11,16,21,26,31,36 --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=euclidean,geodesic
  - t2e report runs/rxr8_none runs/rxr8_dev --out docs/campaigns/rxr_val_unseen_8
notes:
  - "Without dialogue every agent reaches 1/8 (episode 16; NE 10.8-11.4 m, nDTW 13-23 %): the long instructions lose the stand-in early. T2E + GTA: 4/8 with either oracle (+37.5 SR points, paired), NE 4.37 m (straight-line) and 3.51 m (geodesic), SDTW 1.4 -> 18.4 % and 20.6 %, at 3.9 and 3.4 questions an episode (Rate 19.6 % and 18.2 % of steps). The paper on RxR-CE: GTA 46.2 -> 62.9 SR with T2E."
  - "Episode 21 stops at its first step, 10.8 m from the goal, under every condition: the stand-in takes an object it sees from the start for the goal, and no trigger fires before a stop."
  - "Falls: two (one per oracle, episode 6), both recovered."
