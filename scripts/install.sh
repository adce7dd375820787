#!/usr/bin/env bash
# Install sdp-drake and everything it needs on a fresh machine (Debian, Python 3.10+, root or sudo).
# Idempotent: a second run installs nothing new. Used by the README's Quick start and by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."

# Headless rendering (RenderEngineVtk's EGL backend) needs libEGL and Mesa.
if ! ldconfig -p | grep -q 'libEGL.so.1'; then
  SUDO=$([ "$(id -u)" = 0 ] && echo "" || echo sudo)
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q libegl1 libegl-mesa0 libgl1-mesa-dri
fi

# torch first, pinned to the CPU build this machine kind carries on disk; a plain `torch`
# requirement would otherwise pull a multi-GB CUDA build. Users with GPUs install their own.
python -c "import torch" 2>/dev/null || python -m pip install -q "torch==2.13.0"
python -m pip install -q -e ".[test]"
