#!/usr/bin/env bash
# Install sdp-drake and everything it needs on a fresh machine (Debian, Python 3.10+, root or sudo).
# Idempotent: a second run installs nothing new. Used by the README's Quick start and by .ci/run.
#
#   bash scripts/install.sh          # the package, its Python dependencies and the system libraries
#   bash scripts/install.sh --test   # also what the tests need beyond that: headless Chromium
set -euo pipefail
cd "$(dirname "$0")/.."

WITH_TEST=0
for arg in "$@"; do
  case "$arg" in
    --test) WITH_TEST=1 ;;
    -h|--help) sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "install.sh: unknown argument: $arg (usage: bash scripts/install.sh [--test])" >&2; exit 2 ;;
  esac
done

SUDO=$([ "$(id -u)" = 0 ] && echo "" || echo sudo)
APT_UPDATED=0
# apt_install PACKAGE...: Debian packages, non-interactively, after one `apt-get update` per run.
apt_install() {
  if [ "$APT_UPDATED" = 0 ]; then
    $SUDO apt-get update -q
    APT_UPDATED=1
  fi
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@"
}

# Headless rendering (RenderEngineVtk's EGL backend) needs libEGL and Mesa.
if ! ldconfig -p | grep -q 'libEGL.so.1'; then
  apt_install libegl1 libegl-mesa0 libgl1-mesa-dri
fi

# Graphviz's `dot`: the notebooks draw the systems' diagrams with it.
if ! command -v dot >/dev/null 2>&1; then
  apt_install graphviz
fi

# Headless Chromium (--test only): tests/test_meshcat_browser.py opens a Meshcat recording in it.
if [ "$WITH_TEST" = 1 ] && ! command -v chromium >/dev/null 2>&1; then
  apt_install chromium
fi

# torch first, pinned to the CPU build this machine kind carries on disk; a plain `torch`
# requirement would otherwise pull a multi-GB CUDA build. Users with GPUs install their own.
python -c "import torch" 2>/dev/null || python -m pip install -q "torch==2.13.0"
python -m pip install -q -e ".[test]"
