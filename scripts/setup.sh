#!/usr/bin/env bash
# Create .venv (if missing) and install talk2escape with its test extras and the MJX backend (CPU JAX). Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[test,mjx]'
