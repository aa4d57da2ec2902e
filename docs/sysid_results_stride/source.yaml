order: 38.7
title: "Identification with the fit's last pass on every second window (t2e bench sysid --window-stride 2)"
setting: >-
  `t2e bench sysid` as in the section above, on a reality not seen before, random:318 (twelve motor strengths
  0.85-1.10, a 1.02 kg payload, damping 0.17, friction loss 0.47, a 0.57 ms lag, 20 ms latency, reflective surfaces).
  One collection (the fit log and the held-out log), fitted twice: the last pass on every second window, then on
  every window (the default). The two coarse passes read every third window both times.
measured: >-
  on a 2-core x86_64 machine (CPU only), each fit alone on it, at commit 7a75552 (the option came in e45f913; the fit is otherwise unchanged).
  This machine ran the test suite in 1101 s where the one of the section above took 1906 s, so the fit times are
  not comparable with that section's
commands:
  - "t2e bench sysid --json --reality random:318 --window-stride 2 --out runs/sysid_r318_s2   # random_318_stride2.json: collects, then fits"
  - "t2e bench sysid --json --reality random:318 --window-stride 1 --out runs/sysid_r318_s2   # random_318_stride1.json: the same logs fitted again"
  - "t2e bench sysid --json --reality nominal.yaml --window-stride 2 --out runs/sysid_nominal_s2   # nominal_stride2.json: an empty file, the nominal robot"
notes:
  - "Every second window: fit 514 s (the 600 s goal met on this machine), 16/16 within goal, coverage 0.84 (21 of 25: one motor strength by 0.02 %, damping by 0.32 % and two of the payload's centre-of-mass coordinates by 0.15 and 0.26 mm miss), held-out open-loop RMSE ratio 0.159."
  - "Every window: fit 644 s (over the goal), 16/16 within goal, coverage 0.80 (three motor strengths, the payload 1.0188 kg for 1.02 and the lag 0.645 ms for 0.57 miss), ratio 0.159. Every second window took 0.80 of the time here (the coarse passes are a larger share of this fit than of the tests' 30 s log's, where it took 0.47)."
  - "The nominal robot at every second window: fit 508 s, 16/16 within goal, coverage 0.92 (23 of 25): damping 0.20071 [0.20022, 0.20121] and the lag 0.47 ms [0.459, 0.480] miss the nominal 0.2 and 0. So the goal that a nominal reality identifies as nominal (every interval holds the nominal value) fails at stride 2; the section above met it on every window. The default stays every window."
