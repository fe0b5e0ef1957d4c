"""The ZoomOut baseline (pyFM) as the DAG runs it."""

import subprocess
import sys

from conftest import REPO

# One map per process, as the stage computes it (ARPACK's start vector depends on the calls made before
# in the same process, so two maps in one process may differ by eigenvector signs).
ONE_MAP = """
import hashlib, sys
import numpy as np
sys.path.insert(0, {tests!r})
from conftest import icosphere
from nssm.baselines.zoomout import zoomout_vertex_map
V, F = icosphere(4)  # 2562 vertices: more than the preset's 1000 samples
vmap = zoomout_vertex_map(V, F, V * np.array([1.0, 1.2, 0.9]), F, "paper")
assert vmap.shape == (len(V),)
print(hashlib.sha256(vmap.tobytes()).hexdigest())
"""


def test_the_paper_preset_gives_the_same_map_every_run():
    # zoomout_refine(subsample=...) starts pyFM's farthest-point sampling from an unseeded generator;
    # the baseline seeds it, so a rerun of the stage reproduces its map
    code = ONE_MAP.format(tests=str(REPO / "tests"))
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240) for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr[-2000:]
    assert runs[0].stdout == runs[1].stdout
