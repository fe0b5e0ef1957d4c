#!/usr/bin/env bash
# Create the nssm environment from scratch: system libraries for offscreen rendering, then a
# virtual environment with the CPU build of torch and the pinned requirements.
set -euo pipefail
VENV="${1:-.venv}"
cd "$(dirname "$0")/.."

# pyrender renders offscreen through OSMesa on CPU-only machines.
if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then
    if command -v apt-get >/dev/null 2>&1; then
        SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libosmesa6 >/dev/null
    else
        echo "warning: libOSMesa not found and apt-get unavailable; install OSMesa for render-views" >&2
    fi
fi

if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
PIP="$VENV/bin/python -m pip"
$PIP install -q --upgrade pip
# The CPU build first: a plain `torch` requirement would pull several GB of CUDA libraries.
$PIP install -q torch==2.13.0
$PIP install -q -r envs/requirements.txt
# pyrender pins PyOpenGL 3.1.0, which breaks OSMesa; 3.1.10 works (pip's pin warning is expected).
$PIP install -q PyOpenGL==3.1.10
$PIP install -q --no-deps -e .
$VENV/bin/python -c "import nssm, torch, igl, pymeshlab, trimesh, h5py, snakemake; print('nssm environment ready: torch', torch.__version__)"
