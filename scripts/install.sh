#!/usr/bin/env bash
# Install sdp-drake and everything it needs on a fresh machine (Debian, Python 3.10+, root or sudo).
# Idempotent: a second run installs nothing new. Used by the README's Quick start and by .ci/run.
#
#   bash scripts/install.sh          # the package, its Python dependencies and the system libraries
#   bash scripts/install.sh --test   # also the test extras (.[test]) and headless Chromium
#   bash scripts/install.sh --freeze # rewrite constraints.txt from this environment's versions
#   bash scripts/install.sh --interop  # also .venv-interop: LeRobot's and robomimic's readers (--test does too)
#
# Python: $PYTHON if set, else the project's .venv if an earlier run made one, else python3 (or
# python). One that refuses `pip install` (PEP 668: an EXTERNALLY-MANAGED file in its standard
# library folder, as with Debian 12's /usr/bin/python3) gets a virtual environment, .venv in the
# project, and everything goes there; `sdp-drake` is then linked into /usr/local/bin ($LINK_DIR).
# Versions: constraints.txt (the CI environment's exact versions), within pyproject.toml's ranges.
set -euo pipefail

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

# system_stdlib PYTHON: the interpreter's standard library folder; nothing inside a virtual
# environment, which PEP 668 never counts as externally managed.
system_stdlib() {
  "$1" -c 'import sys, sysconfig; print("" if sys.prefix != sys.base_prefix else sysconfig.get_path("stdlib"))'
}

# externally_managed STDLIB_DIR: true when the folder carries PEP 668's EXTERNALLY-MANAGED marker.
externally_managed() {
  [ -n "$1" ] && [ -f "$1/EXTERNALLY-MANAGED" ]
}

# project_python PYTHON: the interpreter to install into (on stdout): PYTHON itself, or, when PYTHON
# is externally managed, that of .venv in the current folder, made with PYTHON if missing (with
# Debian's python3-venv, installed first when PYTHON cannot make one).
project_python() {
  if ! externally_managed "$(system_stdlib "$1")"; then
    echo "$1"
    return
  fi
  if [ ! -x .venv/bin/python ]; then
    if ! "$1" -m venv .venv >&2; then
      rm -rf .venv
      apt_install python3-venv >&2
      "$1" -m venv .venv >&2
    fi
  fi
  echo "$PWD/.venv/bin/python"
}

# write_constraints PYTHON: constraints.txt from what PYTHON has installed of sdp-drake[test,
# tensorboard]'s requirements, transitively; public versions only (torch 2.13.0+cpu: torch==2.13.0).
write_constraints() {
  "$1" - >constraints.txt <<'EOF'
import importlib.metadata as md
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

pins, todo = {}, [("sdp-drake", {"test", "tensorboard"})]
while todo:
    name, extras = todo.pop()
    for text in md.requires(name) or []:
        req = Requirement(text)
        key = canonicalize_name(req.name)
        if key in pins or not (req.marker is None or any(req.marker.evaluate({"extra": e}) for e in extras | {""})):
            continue
        pins[key] = Version(md.version(req.name)).public
        todo.append((req.name, set(req.extras)))
print("# The CI environment's exact versions of what sdp-drake[test,tensorboard] needs, transitively.")
print("# Used by scripts/install.sh (pip install -c constraints.txt); rewrite: bash scripts/install.sh --freeze")
print("\n".join(f"{k}=={v}" for k, v in sorted(pins.items())))
EOF
}

# interop_env PYTHON: .venv-interop, made with PYTHON, holding lerobot-dataset (sdp-drake export
# --format lerobot writes through it) and robomimic, which tests/test_interop.py reads our files
# with. Its own environment: lerobot-dataset pins huggingface-hub<0.36, av<16 and an older numpy,
# against the main environment's transformers and diffusers. sdp-drake goes in without its
# dependencies (the export imports neither Drake nor torch's users). torchvision and robomimic
# without theirs: PyPI's torchvision requires one exact (CUDA) torch; robomimic requires torchvision
# and trainers that reading files does not need.
interop_env() {
  local ipy=$PWD/.venv-interop/bin/python
  [ -x "$ipy" ] || "$1" -m venv .venv-interop
  "$ipy" -c "import torch" 2>/dev/null || "$ipy" -m pip install -q "torch==2.13.0"
  "$ipy" -m pip install -q "lerobot-dataset==0.4.4" "h5py==3.16.0" "six==1.17.0" "matplotlib==3.11.2"
  "$ipy" -m pip install -q --no-deps "torchvision==0.21.0" "robomimic==0.3.0" -e .
  echo "install.sh: LeRobot and robomimic are in $PWD/.venv-interop (sdp-drake export runs there)"
}

main() {
  local with_test=0 freeze=0 with_interop=0 arg
  for arg in "$@"; do
    case "$arg" in
      --test) with_test=1; with_interop=1 ;;
      --freeze) freeze=1 ;;
      --interop) with_interop=1 ;;
      -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
      *) echo "install.sh: unknown argument: $arg (usage: bash scripts/install.sh [--test] [--interop] [--freeze])" >&2; exit 2 ;;
    esac
  done
  cd "$(dirname "$0")/.."

  local base py
  if [ -n "${PYTHON:-}" ]; then base=$PYTHON
  elif [ -x .venv/bin/python ]; then base=$PWD/.venv/bin/python
  else base=$(command -v python3 || command -v python)
  fi
  if [ "$freeze" = 1 ]; then
    write_constraints "$base"
    echo "install.sh: wrote constraints.txt from $base"
    exit 0
  fi

  # Headless rendering (RenderEngineVtk's EGL backend) needs libEGL and Mesa.
  if ! ldconfig -p | grep -q 'libEGL.so.1'; then
    apt_install libegl1 libegl-mesa0 libgl1-mesa-dri
  fi

  # Xvfb: RenderEngineGl (--renderer gl) needs an X display; the commands start one themselves.
  if ! command -v Xvfb >/dev/null 2>&1; then
    apt_install xvfb
  fi

  # Graphviz's `dot`: the notebooks draw the systems' diagrams with it.
  if ! command -v dot >/dev/null 2>&1; then
    apt_install graphviz
  fi

  # Headless Chromium (--test only): tests/test_meshcat_browser.py opens a Meshcat recording in it.
  if [ "$with_test" = 1 ] && ! command -v chromium >/dev/null 2>&1; then
    apt_install chromium
  fi

  py=$(project_python "$base")
  if [ "$py" != "$base" ]; then
    echo "install.sh: $base refuses pip install (PEP 668, externally managed), so sdp-drake goes into" \
         "the virtual environment $PWD/.venv"
  fi

  # torch first, pinned to the CPU build this machine kind carries on disk; a plain `torch`
  # requirement would otherwise pull a multi-GB CUDA build. Users with GPUs install their own.
  "$py" -c "import torch" 2>/dev/null || "$py" -m pip install -q -c constraints.txt "torch==2.13.0"
  "$py" -m pip install -q -c constraints.txt -e "$([ "$with_test" = 1 ] && echo ".[test]" || echo ".")"

  if [ "$with_interop" = 1 ]; then
    interop_env "$py"
  fi

  if [ "$py" = "$PWD/.venv/bin/python" ]; then
    # The Quick start's `sdp-drake` works without activating the environment.
    local link_dir=${LINK_DIR:-/usr/local/bin}
    if [ "$(readlink -f "$link_dir/sdp-drake" || true)" != "$(readlink -f .venv/bin/sdp-drake)" ]; then
      $SUDO ln -sfn "$PWD/.venv/bin/sdp-drake" "$link_dir/sdp-drake"
    fi
    echo "install.sh: installed into $PWD/.venv; sdp-drake is .venv/bin/sdp-drake (linked as" \
         "$link_dir/sdp-drake). For python and pytest: source .venv/bin/activate"
  fi
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  main "$@"
fi
