order: 38.5
title: "Identification from logs whose sway sweeps the payload servo, in under ten minutes"
setting: >-
  `t2e bench sysid` on fresh logs of random:2 and of a reality not seen before, random:88 (a 0.88 kg payload, 10 ms
  latency, a 0.22 ms lag): the bridge serves the payload (camera at 1 Hz), the floor plan's
  sway sweeps the payload's servo over the payload's own link (out to 1.5 rad, a multisine of +-1.1 rad at 0.2-0.7 Hz,
  back), the log carries its measured angle (`/lowlevel/servo`) and the replay turns the simulated servo as logged;
  60 s fitted, a 40 s held-out log replayed; the lag-aware three-pass fit of the section above, unchanged.
measured: >-
  on a 2-core x86_64 machine (CPU only), each run alone on it, fresh logs of both realities at commit 2a9ec97 (the
  fit's trial steps replayed on both cores, the optimiser's regulariser growing by 10^0.5 per rejected trial):
  random_2.json fit 422 s, random_88.json fit 363 s, nominal.json fit 410 s; random_41.json (commit 0511ff8) fit 339 s
commands:
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2_mu     # random_2.json"
  - "t2e bench sysid --json --reality random:88 --out runs/bench_sysid_r88_mu   # random_88.json"
  - "t2e bench sysid --json --reality nominal.yaml --out runs/bench_sysid_nominal_mu   # nominal.json (an empty file: the nominal robot)"
  - "t2e bench sysid --json --reality random:41 --out runs/bench_sysid_r41   # random_41.json (a reality not seen before)"
notes:
  - "random:2: coverage 0.92 (23 of 25 elements), 16/16 estimates within their goals; every motor strength within 0.01 %, damping -0.06 %, armature -0.03 %, payload 0.151 kg for 0.152; the lag 0.984 ms with an interval of 0.955-1.014 ms that holds the truth (0.99 ms). The misses are one strength (0.87432 for 0.8744) and the payload's centre-of-mass offset in y (-47.8 mm for -47.1). Held-out open-loop RMSE ratio (calibrated / nominal) 0.176 (goal 0.5)."
  - "random:88: coverage 0.92 (23 of 25), 16/16 within goal, every strength within 0.01 %, the payload 0.8776 kg for 0.877, damping +0.01 %, the lag fitted 0 for 0.22 ms (interval up to 0.42 ms, holding it), latency 10 ms; the misses are one strength (0.862857 for 0.8628) and the payload's mass, by 0.6 g. Held-out RMSE ratio 0.163."
  - "The fits take 422 s and 363 s, under the 600 s goal. Before (same logs' kind, same machine) they took 637 s and 854 s: half of that was the optimiser's rejected trial steps, each a full replay on one core, some forty in a row while its regulariser climbed by MuJoCo's default factor of 10^0.1. Re-fitting random:88's earlier log with both changes: 429 s against 908 s, the same estimates within their intervals."
  - "The nominal robot (an empty reality file) still does not identify as nominal: coverage 0.72, 16/16 within goal, but damping -1.6 %, armature -1.5 %, foot friction -0.12 % and 4 of 12 strengths (by 0.04-0.08 %) miss their intervals; payload 0.07 g, lag 0 (interval up to 0.25 ms) and latency 0 hold. The held-out RMSE is 7.9e-05 rad under the nominal model itself: the bias in damping and armature over DDS (1.2-1.4 % in the earlier sections) remains unexplained."
  - "random:41, a reality not seen before (a 1.82 kg payload, 6 ms latency, a 0.71 ms lag): coverage 0.84 (21 of 25), 16/16 within goal, fit 339 s; every strength within 0.03 %, the payload 1.8215 kg for 1.82, damping -0.03 %, the lag 0.711 ms for 0.71 (interval holding it); the misses are three strengths (by 0.01-0.03 %) and the payload's y offset (by 0.09 mm). Held-out RMSE ratio 0.192."
