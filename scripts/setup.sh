#!/usr/bin/env bash
# Sets up everything apvlm needs on a fresh Debian/Ubuntu machine: the system libraries for
# headless OpenGL (EGL through Mesa's llvmpipe, no GPU or display needed) and a virtual
# environment with the package and its test tools. Safe to run again: it installs only what is
# missing.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }
if ! have_lib libEGL.so.1 || ! have_lib libEGL_mesa.so.0 || ! have_lib libGL.so.1; then
  packages="libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libgles2"
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing headless OpenGL libraries: $packages"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $packages >/dev/null
  else
    echo "setup: headless rendering needs: sudo apt-get install $packages" >&2
    exit 1
  fi
fi

# The viewer's tests open the pages in Debian's headless Chromium.
if [ "${APVLM_NO_BROWSER:-0}" != 1 ] && ! command -v chromium >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing chromium (for the viewer's browser tests)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "setup: the viewer's tests need chromium: sudo apt-get install chromium (or set APVLM_NO_BROWSER=1)" >&2
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -e ".[test]"
# An editable install leaves src/ uncompiled, and with PYTHONDONTWRITEBYTECODE set (as on some CI
# machines) every command would compile again each module it imports (`apvlm run` imports about
# 90). Python reads the .pyc files written here whatever that variable says, and compiles in
# memory only a module edited since.
"$VENV/bin/python" -m compileall -q src
touch "$VENV/.installed"
