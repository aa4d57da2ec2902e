order: 40
title: "Identification on loopback: t2e bench sysid"
setting: >-
  `t2e bench sysid` serves a reality (`--reality random:SEED` or a file) with `t2e sim serve` in lockstep, collects
  60 s of the floor excitation plan and a 40 s held-out log with `t2e sysid collect` over CycloneDDS on loopback
  (each in a process of its own), fits the first log with `t2e sysid fit`'s code (mujoco.sysid's optimiser, two
  worker processes), replays the held-out log under the nominal and the calibrated model, and only then reads the
  truth the bridge wrote. Goals: motor strength within 5 %, latency within 2 ms, payload within 0.3 kg, damping and
  dry friction within 30 %. "Interval holds truth" counts every identified element, the gyro bias included; the
  command latency's truth is the reality's latency alone, while the fit sees it plus the actuator lag (lumped).
measured: >-
  the commit of this page on a 2-core x86_64 machine (CPU only), the benchmarks one after another while a
  campaign ran beside them at the lowest priority (nice 19); one JSON file per run. These fits still fitted the
  command latency as a constant (before each tick's command was read from the torque reports: the next section)
commands:
  - "t2e bench sysid --json --reality random:2"
  - "t2e bench sysid --json --reality random:3"
  - "t2e bench sysid --json --reality random:17   # a reality not looked at while the fit was built"
  - "t2e bench sysid --json --reality nominal.yaml   # an empty file: the nominal robot"
