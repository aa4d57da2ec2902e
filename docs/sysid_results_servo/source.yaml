order: 38.5
title: "Identification from logs whose sway sweeps the payload servo"
setting: >-
  `t2e bench sysid` on fresh logs of random:2 and of a reality not seen before, random:88 (a 0.88 kg payload, 10 ms
  latency, a 0.22 ms lag): the bridge serves the payload (camera at 1 Hz), the floor plan's
  sway sweeps the payload's servo over the payload's own link (out to 1.5 rad, a multisine of +-1.1 rad at 0.2-0.7 Hz,
  back), the log carries its measured angle (`/lowlevel/servo`) and the replay turns the simulated servo as logged;
  60 s fitted, a 40 s held-out log replayed; the lag-aware three-pass fit of the section above, unchanged.
measured: >-
  on a 2-core x86_64 machine (CPU only), each run alone on it: random_2.json at commit 0cfe872 (collection 175 s,
  fit 637 s), random_88.json at commit fc136c2 (fit 854 s)
commands:
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2_servo   # random_2.json"
  - "t2e bench sysid --json --reality random:88 --out runs/bench_sysid_r88       # random_88.json"
notes:
  - "Coverage 0.92 (23 of 25 elements), 16/16 estimates within their goals; every motor strength within 0.01 %, damping -0.03 %, armature -0.03 %, payload 0.151 kg for 0.152; the lag 0.992 ms with an interval of 0.962-1.022 ms that holds the truth (0.99 ms), where on the earlier logs its interval was a few microseconds wide and missed. The two misses are the payload's centre-of-mass offset in y and z (-47.6 mm for -47.1, -12.5 for -12.7), within half a millimetre."
  - "Held-out open-loop RMSE ratio (calibrated / nominal) 0.175 (goal 0.5)."
  - "random:88: coverage 0.80 (20 of 25), 16/16 within goal, every strength within 0.02 %, the payload 0.876 kg for 0.877, damping -0.07 %, the lag fitted 0 for 0.22 ms (interval up to 0.40 ms, holding it), latency 10 ms; the misses are three strengths by under 0.02 %, the payload by 1.4 g and its y offset by 0.2 mm. Held-out RMSE ratio 0.163."
  - "Not met: the fits took 637 s (random:2) and 854 s (random:88), over the 600 s goal (427-645 s on the earlier logs, whose sway had no servo)."
