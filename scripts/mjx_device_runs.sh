#!/bin/bash
# On the device machine, after scripts/build_device_site.sh built .dev/:
# bash scripts/mjx_device_runs.sh A: the KKT inverse three ways at 16384 robots (6 s, cold); B: the committed way at 16384 cold and
# warm, 65536 (chunks), 4096 (CPU reference). Each part fits one 600 s call.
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
else
run b16384_cold 110 --batch 16384 --no-cpu-reference
run b16384_warm 70 --batch 16384 --no-cpu-reference
run b65536 160 --batch 65536 --no-cpu-reference
run b4096 150 --batch 4096
fi
} 2>&1 | tee $OUT/log.txt
for f in $OUT/*.json; do python3 -c "import json,sys; d=json.load(open('$f')); print('$f', d['steps_per_s'], d['wall_s'], d['compile_s'], d['falls'], d['vel_rmse_robot0'], d.get('equivalence_vel_rms_mps'))" 2>&1 | tail -1; done
du -sh /tmp/jaxcache
