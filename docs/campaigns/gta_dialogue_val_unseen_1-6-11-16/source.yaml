order: 12
title: "The GTA style with the deviation trigger on val_unseen episodes 1, 6, 11, 16: following the guide by its map"
setting: >-
  The GTA-style agent with the offline MLLM stand-in, faults `field`, the deviation trigger with the geodesic and the
  straight-line (euclidean) oracle, on episodes 1, 6, 11 and 16 of `val_unseen` (houses 100-103, development
  episodes). The stand-in's GTA mode follows a hint whose straight way is shut by the map's candidate with the least
  walk to it plus straight line from it to the hinted goal, counts a candidate it was stopped short of as shut, and
  does not backtrack while it walks up to the goal object. The folder is the campaign with those rules; the notes
  give the same campaign on the code before them, run the same hour.
measured: >-
  commit 6a0fb32, 2 workers on a 2-core machine (about 4.5 min for
  the 8 episodes); before: commit 71e392b, same machine, same hour
commands:
  - t2e eval --out runs/gta_detour_after2 --data val_unseen --episodes 1,6,11,16 --faults field --set navigation.agent=gta --set dialogue.trigger=deviation --matrix dialogue.oracle=geodesic,euclidean --workers 2
  - t2e report runs/gta_detour_after2 --out docs/campaigns/gta_dialogue_val_unseen_1-6-11-16
notes:
  - "SR 2/4 with either oracle (episodes 11 and 16; NE 4.09 m geodesic, 4.03 m straight-line; 3.75 and 4.25 questions per episode). On the code before these rules (commit 71e392b, same episodes, same hour): SR 0/4 with both (NE 8.39 m and 7.01 m); with the detour rule alone: 0/4 (NE 5.02 m and 6.37 m; episode 16 ended 0.29 m from the goal without stopping, backtracking away from the lamp it had walked up to)."
  - "Episode 6 stops at step 6 at the wrong bed with no question asked (the deviation trigger does not fire while the robot nears a look-alike goal); episode 1 runs to the step limit."
  - "Development episodes: the rules were written while reading these episodes' transcripts. Held-out houses: the section on val_unseen houses 104-111."
