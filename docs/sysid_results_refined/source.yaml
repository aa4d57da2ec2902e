order: 40
title: "Identification with each window's start refined: the fit in two passes"
setting: >-
  `t2e bench sysid` (reality served over CycloneDDS on loopback, 60 s floor plan fitted, a held-out log of another
  length replayed), with each window's start height and velocity fitted to its first 50 ms (`ReplayConfig.refine_start_s`)
  and the fit in two passes: every third window from the stance-foot inference, then all windows from starts
  refined under the first pass's robot. Each run re-fitted the logs collected for the section below
  (`--out` on a folder that holds both logs fits them again), so the two sections differ by the fit alone.
measured: >-
  commit d9e3d0d on a 2-core x86_64 machine (CPU only), alone on it; one JSON file per run
commands:
  - "t2e bench sysid --json --reality random:2 --out runs/bench_sysid_r2"
  - "t2e bench sysid --json --reality random:3 --out runs/bench_sysid_r3"
  - "t2e bench sysid --json --reality nominal.yaml --out runs/bench_sysid_nominal   # an empty file: the nominal robot"
notes:
  - "Why: on an in-process log the stance-foot inference of a window's start is off by 0.58 mm in height (always low) and 3 mm/s in velocity; under the true parameters that leaves a mean-square scaled misfit of 0.0060, and from the simulator's true starts 5e-12 (the replay itself is exact). Refined on the first 50 ms under the truth: 2e-5 (height error 0.002 mm, velocity 0.2 mm/s). Refined under the nominal robot instead, the log of random:3 (1.9 kg payload) misfits by 0.080 under the truth: hence the two passes."
  - "Errors against the truth fell from up to 1.8 % (damping), 1.3 % (armature) and 13 g (payload) to at most 0.03 % for every motor strength; damping and armature are still 1.5 % and 0.7 % off on random:2 and 1.5 % and 1.3 % on the nominal robot, inside their goals but outside their intervals."
  - "Coverage 0.875 (random:2) and 0.917 (random:3), 0.75 for the nominal robot, where damping, armature, foot friction and 3 of 12 strengths miss 1.0 by 0.01-0.02 %: the nominal robot does not yet identify as nominal."
  - "What remains on the nominal log over DDS, measured by the Gauss-Newton step from the truth: damping -1.25 %, armature -1.16 %, mostly from the joint positions. It is not the link's number formats: float32 states and whole-newton foot forces applied to an in-process log move damping by 0.18 % and armature by 0.19 %; the foot forces' rounding is the misfit's largest part (0.0034 of 0.0006 + 0.0034 under the truth), white and harmless."
  - "The held-out RMSE ratio rose (0.027-0.047 to 0.15-0.17) because the nominal model's prediction improved more than the calibrated one's: held-out replays refine their starts too, under the model they judge."
  - "Fits took 405 s and 475 s of the 600 s allowed (two passes, 16-20 iterations)."
