#!/usr/bin/env bash
# Create .venv (if missing) and install talk2escape with its test, hardware, MJX (CPU JAX), campaign (Ray), console
# (web console), tune (Optuna), gemini (Google's client) and validate (mujoco.sysid, evo) extras. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[test,hardware,mjx,campaign,console,tune,gemini,validate]'
# compile the 500 Hz controller kernels (numba, control/kernels.py) into their cache now, not in the first
# run that needs them (about 20 s once; a real-time controller must not start with it)
.venv/bin/python -c "from talk2escape.control.locomotion import LocomotionController; LocomotionController()"
# pyrealsense2's wheel loads the system's libusb; install it where we can (root with apt), else say so
if ! ldconfig -p 2>/dev/null | grep 'libusb-1.0.so.0' >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    (apt-get install -y -qq libusb-1.0-0 >/dev/null 2>&1 || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq libusb-1.0-0 >/dev/null 2>&1; }) \
      || echo "setup.sh: could not install libusb-1.0-0: pyrealsense2 (the RealSense driver) will not load" >&2
  else
    echo "setup.sh: libusb-1.0 is missing: install it (apt-get install libusb-1.0-0) for pyrealsense2" >&2
  fi
fi
# the console's browser tests (and t2e bench console) drive Debian's headless chromium through its chromedriver
if ! [ -x /usr/bin/chromium ] || ! [ -x /usr/bin/chromedriver ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    (apt-get install -y -qq chromium chromium-driver >/dev/null 2>&1 || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq chromium chromium-driver >/dev/null 2>&1; }) \
      || echo "setup.sh: could not install chromium and chromium-driver: the console's browser tests will be skipped" >&2
  else
    echo "setup.sh: chromium or chromium-driver is missing: install them (apt-get install chromium chromium-driver) for the console's browser tests" >&2
  fi
fi
# t2e tune --storage's test starts a PostgreSQL server from Debian's packages on loopback
if ! command -v initdb >/dev/null && ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    (apt-get install -y -qq postgresql >/dev/null 2>&1 || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq postgresql >/dev/null 2>&1; }) \
      || echo "setup.sh: could not install postgresql: the tuning storage test will be skipped" >&2
  else
    echo "setup.sh: PostgreSQL is missing: install it (apt-get install postgresql) for the tuning storage test" >&2
  fi
fi
