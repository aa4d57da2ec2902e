#!/bin/bash
# On the device machine, after scripts/build_device_site.sh built .dev/:
# bash scripts/mjx_device_runs.sh A: the KKT inverse three ways at 16384 robots (6 s, cold); B: the committed way at 16384 cold and
# warm, 65536 (chunks), 4096 (CPU reference); C: matrix-product precision presets, D: line-search iterations, each at
# 16384 robots with the CPU reference (equivalence); E: the MPC's KKT systems by inverse and by Riccati recursion (16384
# with the CPU reference, then the Riccati one with --breakdown); F: the Riccati KKT solves with --breakdown, then with
# precision presets and 3 line-search iterations; G: the Riccati KKT solves at 16384 robots, then 32768 and 65536 robots
# in one chunk each; H: the same with the inverse KKT solves (the baseline on the same machine). Each part fits one
# 600 s call. I: the committed defaults (Riccati KKT solves, chunks up to 65536): 65536 cold, then warm.
mkdir -p /tmp/d && tar -C /tmp/d -xJf .dev/site312.tar.xz
export MUJOCO_GL=egl PYTHONUNBUFFERED=1 T2E_JAX_CACHE=/tmp/jaxcache
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
T="python3 .dev/t2e.py bench mjx --json --seconds 6"
P=talk2escape/control/jax_qp.py
cp $P /tmp/jax_qp.orig
run() { name=$1; to=$2; shift 2; echo "=== $name $(date +%T)"; timeout $to $T "$@" > $OUT/$name.json; echo "=== $name rc=$? $(date +%T)"; }
variant() { python3 - "$1" <<'PY'
import sys
p = "talk2escape/control/jax_qp.py"; s = open("/tmp/jax_qp.orig").read()
old = "    Li = jax.scipy.linalg.solve_triangular(L, jnp.eye(n, dtype=dt), lower=True)\n    Kinv = Li.T @ Li\n"
new = {"cho": "    Kinv = jax.scipy.linalg.cho_solve((L, True), jnp.eye(n, dtype=dt))\n",
       "inv": "    Kinv = jnp.linalg.inv(K)\n"}[sys.argv[1]]
assert old in s; open(p, "w").write(s.replace(old, new))
PY
}
{
if [ "$1" = A ]; then
run tri_b16384 170 --batch 16384 --breakdown --no-cpu-reference
variant cho; run cho_b16384 110 --batch 16384 --no-cpu-reference
variant inv; run inv_b16384 110 --batch 16384 --no-cpu-reference
cp /tmp/jax_qp.orig $P
elif [ "$1" = C ]; then
for prec in float32 TF32_TF32_F32_X3 BF16_BF16_F32_X6 tensorfloat32; do
  run prec_${prec}_b16384 150 --batch 16384 --set mjx.matmul_precision=$prec
done
elif [ "$1" = E ]; then
run kkt_inverse_b16384 150 --batch 16384
run kkt_riccati_b16384 150 --batch 16384 --set mjx.qp_kkt=riccati
run kkt_riccati_b16384_breakdown 200 --batch 16384 --breakdown --no-cpu-reference --set mjx.qp_kkt=riccati
elif [ "$1" = F ]; then
R="--set mjx.qp_kkt=riccati"
run riccati_b16384 150 --batch 16384 $R
run riccati_b16384_breakdown 200 --batch 16384 --breakdown --no-cpu-reference $R
run riccati_TF32x3_b16384 150 --batch 16384 $R --set mjx.matmul_precision=TF32_TF32_F32_X3
run riccati_ls3_b16384 150 --batch 16384 $R --set mjx.ls_iterations=3
elif [ "$1" = G ]; then
R="--set mjx.qp_kkt=riccati"
run riccati_b16384 150 --batch 16384 $R
run riccati_b32768_one_chunk 200 --batch 32768 --chunk-batch 32768 --no-cpu-reference $R
run riccati_b65536_one_chunk 220 --batch 65536 --chunk-batch 65536 --no-cpu-reference $R
elif [ "$1" = H ]; then
run inverse_b16384 150 --batch 16384
run inverse_b65536_one_chunk 240 --batch 65536 --chunk-batch 65536 --no-cpu-reference
elif [ "$1" = I ]; then
run default_b65536_cold 150 --batch 65536 --no-cpu-reference
run default_b65536_warm 120 --batch 65536 --no-cpu-reference
elif [ "$1" = D ]; then
for ls in 2 3; do run ls${ls}_b16384 150 --batch 16384 --set mjx.ls_iterations=$ls; done
run best_b16384_breakdown 200 --batch 16384 --breakdown --no-cpu-reference "${@:2}"
else
run b16384_cold 110 --batch 16384 --no-cpu-reference
run b16384_warm 70 --batch 16384 --no-cpu-reference
run b65536 160 --batch 65536 --no-cpu-reference
run b4096 150 --batch 4096
fi
} 2>&1 | tee $OUT/log.txt
for f in $OUT/*.json; do python3 -c "import json,sys; d=json.load(open('$f')); print('$f', d['steps_per_s'], d['wall_s'], d['compile_s'], d['falls'], d['vel_rmse_robot0'], d.get('equivalence_vel_rms_mps'))" 2>&1 | tail -1; done
du -sh /tmp/jaxcache
