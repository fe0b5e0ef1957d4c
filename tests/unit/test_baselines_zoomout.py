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


def test_the_unit_area_preset_does_not_collapse_onto_a_smaller_target():
    """An ellipsoid 1.7 times larger (2.9 times the area) onto itself: pyFM normalises each shape's
    eigenfunctions by its own mass matrix, so the larger shape's spectral coordinates are 1.7 times smaller and
    the README preset's nearest-neighbour map lands on a quarter of the target's vertices; at unit areas
    (zoomout_unit) it reaches most of them."""
    import numpy as np

    from conftest import icosphere
    from nssm.baselines.zoomout import ZOOMOUT_METHODS, zoomout_vertex_map

    V, F = icosphere(3)
    V = V * np.array([1.0, 0.6, 0.35])  # three distinct axes: no degenerate eigenfunctions
    reached = {preset: len(np.unique(zoomout_vertex_map(1.7 * V, F, V, F, preset))) / len(V)
               for preset in ("readme", "readme_unit")}
    assert reached["readme"] < 0.4 and reached["readme_unit"] > 0.75, reached
    assert ZOOMOUT_METHODS["zoomout_unit"] == "readme_unit"
