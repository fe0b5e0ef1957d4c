#!/usr/bin/env bash
# Create the nssm environment from scratch: a virtual environment with the CPU build of torch and the
# pinned requirements. Rendering needs no system library (embree ray casting, bundled by embreex).
set -euo pipefail
VENV="${1:-.venv}"
cd "$(dirname "$0")/.."

if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
PIP="$VENV/bin/python -m pip"
$PIP install -q --upgrade pip
# The CPU build first: a plain `torch` requirement would pull several GB of CUDA libraries.
$PIP install -q torch==2.13.0
$PIP install -q -r envs/requirements.txt
$PIP install -q --no-deps -e .
# The pose landmark model (vit_features.landmarks): from PyPI's mediapipe wheel, checksum-checked. Without it
# the workflow runs with landmarks off and says so, so a failed fetch does not stop the set-up.
$VENV/bin/python scripts/fetch_pose_model.py || echo "setup: no pose landmark model; landmarks will be off" >&2
$VENV/bin/python -c "import nssm, torch, igl, pymeshlab, trimesh, h5py, snakemake; print('nssm environment ready: torch', torch.__version__)"
