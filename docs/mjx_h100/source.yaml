order: 31.5
title: "MJX on the H100 the goal names: 16384 and 65536 robots, compile on a warm cache"
setting: >-
  The runs of the section above (`scripts/mjx_device_runs.sh B`), on one NVIDIA H100 this time: `t2e bench mjx` with the
  shipped locomotion defaults, 6 simulated seconds per robot, one after another on one machine with one compilation
  cache (`T2E_JAX_CACHE`): 16384 robots cold, 16384 again (warm cache), 65536 (four chunks of 16384 through the program
  compiled for 16384) and 4096 (cold for that shape, with the CPU reference).
measured: >-
  commit 5a8be43 (MJX code unchanged since 71e392b) on one NVIDIA H100 80GB HBM3 (81559 MiB, driver 580.178.04), JAX
  0.11.2, mujoco-mjx 3.17.0; the CPU reference on that machine's CPU (one process); one JSON file per run
commands:
  - "export T2E_JAX_CACHE=/tmp/jaxcache"
  - "t2e bench mjx --json --seconds 6 --batch 16384 --no-cpu-reference   # h100_b16384_cold.json, then again: h100_b16384_warm.json"
  - "t2e bench mjx --json --seconds 6 --batch 65536 --no-cpu-reference   # h100_b65536.json"
  - "t2e bench mjx --json --seconds 6 --batch 4096                       # h100_b4096.json"
  - "bash scripts/mjx_device_runs.sh B   # the four, in one call on the device machine"
notes:
  - "On the H100: 16384 robots at 2.16 M steps/s (22.8 s for 3000 ticks), 65536 at 2.17 M (four chunks of 22.7 s), 4096 at 1.61 M (equivalence with the CPU controller 0.0131 m/s), no falls; 189 kB of device memory per robot (3.1 GB at 16384)."
  - "Compile: 36 s cold at 16384 (21.4 s of it XLA), 9.0 s on the warm cache (1.5 s XLA; 4.8 s lowering and 2.7 s building the model are outside the cache): the 30 s goal is met warm."
  - "Goal not met: 2.17 M steps/s at the best batch against the 3 M asked, 9 % below the H200's 2.38-2.40 M (its memory is faster)."
