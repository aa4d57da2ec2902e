#!/bin/bash
# On the device machine, after scripts/build_device_site.sh built .dev/: ADMM iterations per MPC solve against
# throughput, 20 (half the default) and 40 at 16384 robots, and 20 at 4096 with the CPU reference (equivalence).
# Fits one 600 s call.
mkdir -p /tmp/d && tar -C /tmp/d -xJf .dev/site312.tar.xz
export MUJOCO_GL=egl PYTHONUNBUFFERED=1 T2E_JAX_CACHE=/tmp/jaxcache
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
T="python3 .dev/t2e.py bench mjx --json --seconds 6"
run() { name=$1; to=$2; shift 2; echo "=== $name $(date +%T)"; timeout $to $T "$@" > $OUT/$name.json; echo "=== $name rc=$? $(date +%T)"; }
{
run h100_b16384_qp20 120 --batch 16384 --no-cpu-reference --set mjx.qp_iterations=20
run h100_b16384_qp40 100 --batch 16384 --no-cpu-reference
run h100_b4096_qp20 170 --batch 4096 --set mjx.qp_iterations=20
} 2>&1 | tee $OUT/log.txt
