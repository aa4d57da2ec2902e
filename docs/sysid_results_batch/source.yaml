order: 38.8
title: "Identification on a batch of simulations (mujoco.batch): every window of every parameter point together"
setting: >-
  `t2e bench sysid` as in the section above (60 s fit log, 40 s held-out log, three passes, every window in the
  last), with the replay run on `mujoco.batch.Batch`: each 0.5 s window is one simulation of a batch on the fit's
  two threads, a model per parameter point, the motor boards' torque law computed for all windows at once in NumPy;
  a Jacobian's columns run as points x windows simulations (chunks of 1024), and the windows' starts are refined all
  at once. Before, the windows were stepped one by one in Python and a Jacobian's columns were shared among two
  worker processes. random:412 (not seen before: a 1.98 kg payload, damping 0.12, friction loss 0.24, a 0.14 ms
  lag, 4 ms latency) was collected once and fitted by both; random:318 (the section above's reality) and the
  nominal robot were collected afresh and fitted on the batch.
measured: >-
  on a 2-core x86_64 machine (CPU only), each run alone on it: the processes fit at commit 7191784, the batch at
  commit ebd9fd4 (the same residual bit for bit). This machine collected random:318 in 170 s; the section above's
  fit times are from another machine
commands:
  - "t2e bench sysid --json --reality random:412 --out runs/sysid_r412   # random_412_processes.json (at 7191784): collects, then fits"
  - "t2e bench sysid --json --reality random:412 --out runs/sysid_r412   # random_412_batch.json: the same logs fitted again on the batch"
  - "t2e bench sysid --json --reality random:318 --out runs/sysid_r318   # random_318_batch.json"
  - "t2e bench sysid --json --reality nominal.yaml --out runs/sysid_nominal   # nominal_batch.json (an empty file: the nominal robot)"
  - "t2e bench sysid --json --reality random:105 --out runs/sysid_r105   # random_105_batch.json (beside a two-worker campaign)"
notes:
  - "random:412, the same logs: fit 229 s on the worker processes, 163 s on the batch (1.41x), with the same 588 replays and the same estimates to the last digit (estimates.json's params compare equal): coverage 0.88, 16/16 within goal, held-out RMSE ratio 0.122. The misses are the payload's centre of mass in x and y (by 0.05 mm each, intervals 0.05 mm wide) and the lag (0.35 ms for 0.14, interval 0.341-0.350 ms)."
  - "random:318, fresh logs: fit 168 s (644 s on the section above's machine and logs, whose fit could not be re-run here), coverage 0.88, 16/16 within goal, held-out RMSE ratio 0.159; misses: the payload's centre of mass in x and z (by 0.14 and 0.28 mm) and the lag (0.561 ms for 0.57)."
  - "The nominal robot, fresh logs: fit 165 s, coverage 1.00 (every interval holds the nominal value), 16/16 within goal, held-out RMSE ratio 1.000. So the fit meets the 10-minute goal on every window for the three robots here, where the processes took 508-954 s on the earlier machine."
  - "random:105, fresh logs, collected and fitted while a two-worker agent campaign ran on the same two cores: fit 210 s, coverage 0.84 (21 of 25), 16/16 within goal, held-out RMSE ratio 0.155; misses: the armature (0.011732 for 0.0117), the payload's centre of mass in x and z (by 0.05 and 0.06 mm) and the lag (0.708 ms for 0.72). Its earlier logs (section above) had given coverage 0.20 with every strength 0.05-0.12 % high; those logs were not re-fitted, so whether the change is the logs or the code is not known (the residual is the same bit for bit, so not the batch)."
  - "Where a fit's time goes now (cProfile of the random:412 fit): 133 of 171 s in the batch's mj_step (21-24 us a step on one thread, about 12 us on two), 9 s in the torque law and records, 7 s in the residual's projection. The forward-difference Jacobians of the optimiser's iterations are 60 % of the time, its single trial steps 21 %, the intervals' central-difference Jacobian 13 %. Collision geoms other than the feet cannot be dropped from the replay: the shins touch the floor (a replay without them is 1.5x faster and 0.15 rad off)."
