#!/usr/bin/env bash
# Build the package bundle that `t2e bench mjx` and `t2e tune --backend mjx` need on the device machine
# (docs/mjx.md, "On the device machine"): that machine has Python 3.12 with JAX, numpy and scipy, and no
# package index. The bundle is everything else the CPU reference and the MJX rollout import, as cp312
# wheels installed into one folder, trimmed (headers, static and unused Boost libraries, caches) and
# packed with xz so that it travels inside the device tool's 64 MiB limit (~38 MB).
#
#   scripts/build_device_site.sh            -> .dev/site312.tar.xz and .dev/t2e.py (git-ignored via .git/info/exclude)
#
# Needs: pip with internet here, and a Python 3.12 interpreter for the install (PY312, default: pyenv's
# 3.12, else python3.12 on PATH).
set -euo pipefail
cd "$(dirname "$0")/.."
PY312=${PY312:-$( (pyenv root >/dev/null 2>&1 && ls -d "$(pyenv root)"/versions/3.12*/bin/python3.12 2>/dev/null | tail -1) || command -v python3.12 || true)}
[ -n "$PY312" ] && [ -x "$PY312" ] || { echo "build_device_site: no Python 3.12 interpreter (set PY312)" >&2; exit 2; }

PKGS="absl_py==2.5.1 alembic==1.20.1 annotated_doc==0.0.7 annotated_types==0.8.0 cloudpickle==3.1.3 cmaes==0.13.1
cmeel==0.62.0 cmeel_assimp==6.0.5 cmeel_boost==1.90.0 cmeel_console_bridge==1.0.2.3 cmeel_octomap==1.10.0
cmeel_qhull==8.0.2.1 cmeel_tinyxml2==11.0.0 cmeel_urdfdom==6.0.0 cmeel_zlib==1.3.2 coal==3.0.3 colorlog==6.12.0
eigenpy==3.13.0 etils==1.15.0 fsspec==2026.9.0 glfw==2.11.1 greenlet==3.5.6 jinja2==3.1.6 libcoal==3.0.3
libpinocchio==4.1.0 mako==1.4.3 markdown_it_py==4.3.0 markupsafe==3.0.4 mdurl==0.1.2 mujoco==4.0.1
mujoco_core==4.0.1 mujoco_mjx==3.17.0 mujoco_studio==4.0.1 mujoco_studio_wasm==4.0.1 optuna==5.1.0 osqp==1.1.3
packaging==26.4 pin==4.1.0 pydantic==2.14.4 pydantic_core==2.50.5 pyopengl==4.0.0 pyyaml==6.0.5 rich==15.0.0
shellingham==1.5.4 sqlalchemy==2.1.10 tqdm==4.70.1 trimesh==5.2.5 typer==0.29.3 typing_extensions==4.16.0
typing_inspection==0.4.5 websockets==17.4 zipp==4.1.2"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
platforms=""
for p in manylinux_2_28_x86_64 manylinux_2_27_x86_64 manylinux_2_24_x86_64 manylinux_2_17_x86_64 manylinux2014_x86_64 \
         manylinux_2_5_x86_64 manylinux1_x86_64; do platforms="$platforms --platform $p"; done
# shellcheck disable=SC2086
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp $platforms \
  -d "$work/wheels" $PKGS
"$PY312" -m pip install -q --no-index --no-deps --no-compile --target "$work/site312" "$work"/wheels/*.whl

# Trim: Pinocchio's Python extension needs these Boost libraries and nothing under include/, share/, bin/
prefix="$work/site312/cmeel.prefix"
rm -rf "$prefix/include" "$prefix/share" "$prefix/bin" "$prefix/lib/cmake" "$prefix/lib/pkgconfig"
find "$prefix" -name '*.a' -delete
keep=" atomic container filesystem graph python312 serialization "
for f in "$prefix"/lib/libboost_*; do
  n=${f##*/libboost_}; n=${n%%.so*}
  case "$keep" in *" $n "*) ;; *) rm -f "$f" ;; esac
done
find "$work/site312" -name __pycache__ -prune -exec rm -rf {} +
find "$work/site312" -name '*.so*' -type f -exec strip --strip-unneeded {} + 2>/dev/null || true

mkdir -p .dev
grep -qx '/.dev/' .git/info/exclude 2>/dev/null || echo '/.dev/' >> .git/info/exclude
tar -C "$work" -cf - site312 | xz -9 -T2 > .dev/site312.tar.xz
cat > .dev/t2e.py <<'PY'
# Device launcher: the carried site (no pip index there) after the machine's own packages.
import site, sys
site.addsitedir('/tmp/d/site312')
sys.path.insert(0, '.')
from talk2escape.cli.main import app
sys.argv[0] = 't2e'
app()
PY
ls -la .dev/site312.tar.xz
