order: 38.6
title: "Identification with commands named among later-stamped ones too (the nominal robot identifies as nominal)"
setting: >-
  `t2e bench sysid` as in the section above, with three changes: the command alignment searches ten commands
  stamped after each tick as well as 22 before (a command's stamp is the deploy side's clock, which reads late
  where a state took time to arrive or the lockstep bridge waited for the collector), `t2e sysid collect` runs its
  loop under SCHED_FIFO with a 0.5 ms GIL switch interval (as the deployment's controller does), and a fit's later
  passes start 0.2 % of the box off a bound the last pass ended on (was 5 %). Fresh logs of the nominal robot and
  of two realities not seen before, random:105 (a 1.85 kg payload, damping 0.60, a 0.72 ms lag, 6 ms latency) and
  random:230 (a 0.15 kg payload, damping 0.13, no lag, 10 ms latency).
measured: >-
  on a 2-core x86_64 machine (CPU only), each run alone on it, at commit 0358a90. This machine ran the bridge
  slower than the one of the section above (its real-time factor 0.73-0.83 against 0.87-0.92, a collection 282 s
  against 169-189 s), so the fit times are not comparable with that section's
commands:
  - "t2e bench sysid --json --reality nominal.yaml --out runs/s40_nominal   # nominal.json (an empty file: the nominal robot)"
  - "t2e bench sysid --json --reality random:105 --out runs/s40_r105   # random_105.json"
  - "t2e bench sysid --json --reality random:230 --out runs/s40_r230   # random_230.json"
notes:
  - "The nominal robot (an empty reality file): coverage 1.00, every one of the 25 intervals holds the nominal value (it was 0.72 with damping -1.6 % and armature -1.5 %, section above): damping 0.20016 [0.19943, 0.20089], armature 0.02000 [0.019977, 0.020022], every motor strength within 0.008 %, the payload 0.35 g (interval up to 2.5 g), the lag 0.31 ms with an interval from 0 to 0.46 ms, latency 0. Held-out RMSE ratio 1.001 (nothing to gain on the nominal robot). Fit 878 s, over the goal."
  - "random:230: coverage 0.96 (24 of 25 elements), 16/16 within goal; every motor strength within 0.02 %, damping +0.04 %, armature -0.01 %, friction loss -0.05 %, the payload's centre of mass within 0.3 mm, latency 10 ms, lag 0 (interval up to 0.25 ms); the miss is the payload, 148.8 g for 150 g (interval 147.6-149.9 g). Held-out open-loop RMSE ratio (calibrated / nominal) 0.136 (goal 0.5). Fit 724 s, over the 600 s goal."
  - "random:105: 16/16 within goal but coverage 0.20 (5 of 25: foot friction, gyro bias, latency): every motor strength 0.05-0.12 % high, the payload 1.862 kg for 1.848, the lag 0.83 ms for 0.72, damping +0.18 %; held-out RMSE ratio 0.155; fit 954 s (27 iterations, 715 replays), over the goal. With the windows' starts refined under the truth, the Gauss-Newton step from the truth moves the payload by 0.8 g and the strengths by 0.005 %, and with the starts refined under the estimate the truth's cost (4.89e-4) is below the estimate's (5.06e-4): the optimiser stopped short along the valley where stronger motors carry a heavier payload. Not fixed."
  - "Why the nominal robot had not identified as nominal: on its DDS log (no latency), 39 % of the ticks applied the command stamped one tick after them and 10 % two ticks after; a search of earlier commands reproduced only 57 % of the ticks' torque reports, the replay applied the wrong command at the rest, and a Gauss-Newton step from the truth moved damping by -6 % and armature by -7 % (damping and armature alone free). With three later commands searched, 98.5 % of the reports are reproduced and that step is +0.008 % and -0.06 %; with ten, 99.98 % are; an in-process log of the same plan (exact stamps) gives 0.0003 % and 0.004 %."
  - "The first collection of random:105 was stopped by the watchdog (a stale link) and run again; the reason was not kept (the bench now keeps it in collect.stopped_attempts)."
