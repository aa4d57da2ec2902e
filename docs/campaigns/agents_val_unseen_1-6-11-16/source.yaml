order: 11
title: "The three agents on val_unseen episodes 1, 6, 11, 16 (four houses): no dialogue, Chain-of-Thought, the deviation trigger"
setting: >-
  NavGPT, MapGPT and GTA styles with the offline MLLM stand-in, faults `field`, the geodesic oracle, no dialogue
  and the deviation trigger (6 conditions, 24 episodes), and NavGPT and MapGPT with Chain-of-Thought
  (`navigation.reasoning=cot`, no dialogue: 2 conditions, 8 episodes), on episodes 1, 6, 11 and 16 of `val_unseen` (houses
  100-103). At four episodes every interval is wide; the paper's whole grid with the GTA style is
  configs/paper_grid.yaml.
measured: >-
  commit 6b3f13f, 2 workers at the lowest priority on a 2-core machine beside identification benchmarks (about
  70 min); the folder keeps the `t2e report` output (report.json, report.md, paper.tex)
commands:
  - t2e eval --out campaigns/agents4 --data val_unseen --episodes 1,6,11,16 --faults field --set dialogue.oracle=geodesic --matrix navigation.agent=gta,navgpt,mapgpt --matrix dialogue.trigger=none,deviation --workers 2
  - t2e eval --out campaigns/cot4 --data val_unseen --episodes 1,6,11,16 --faults field --set dialogue.oracle=geodesic --matrix navigation.agent=navgpt,mapgpt --matrix navigation.reasoning=cot --matrix dialogue.trigger=none --workers 2
  - t2e report campaigns/agents4 campaigns/cot4 --out reports/agents4
notes:
  - "Chain-of-Thought changed nothing here: the runs are the same as without it (the stand-in's step-by-step re-reading of the instruction never found a later sentence's landmark in plain sight), so it gains less than the dialogue (+50 and +50 SR points), the paper's ordering, trivially."
  - "The GTA style reaches no goal here: in episode 6 it takes the first door on the left where the instruction says the third and stops at the bed it finds there; in episodes 1 and 11 it spends its steps leaving rooms of the wrong kind. Its map does not count doors for it yet."
  - "No episode ended in a fall: four logged one (GTA episodes 1 and 11, MapGPT episode 16) and recovered."
