"""Baselines a user could pick instead of nssm, producing maps in our dense-map format.

ZoomOut (Melzi et al. 2019) through pyFM, in three configurations:

* ``zoomout`` (preset ``readme``): pyFM's README quick start, the strongest setting a user would run:
  100 WKS descriptors (every second one kept), 200 eigenpairs processed, a 30x30 functional map fitted
  with descriptor preservation, Laplacian and descriptor commutativity and the orientation-preserving
  term (``w_descr=1, w_lap=0.1, w_dcomm=1, w_orient=1``), then ZoomOut 30 -> 100 in steps of 5.
* ``zoomout_unit`` (preset ``readme_unit``): the same on both shapes scaled to unit area, as pyFM's own
  examples load meshes (``TriMesh(..., area_normalize=True)``). Where the two shapes' areas differ (TOSCA's
  gorillas cover 1.6-2.7 times a person's area) the spectral coordinates of the larger shape shrink and
  the nearest-neighbour step collapses onto a few target vertices; unit areas avoid that (refine-map does
  the same, ``refine_map.area_normalize``). Which of the two is stronger depends on the dataset, so the
  benchmark tables show both.
* ``zoomout_paper`` (preset ``paper``): as the NSSM paper compares against it: a 4x4 map fitted on
  WKS descriptors, no orientation term, refined by ZoomOut to 50x50 on 1000 sampled points.
"""

from __future__ import annotations

import contextlib
import logging
import time

import numpy as np

from nssm.evaluation.metrics import vertex_map_to_dense

log = logging.getLogger(__name__)

# preset -> (preprocess kwargs, fit kwargs, zoomout_refine kwargs, TriMesh kwargs); the report shows these.
_README = (
    dict(n_descr=100, descr_type="WKS", k_process=200, subsample_step=2),
    dict(K=30, w_descr=1.0, w_lap=0.1, w_dcomm=1.0, w_orient=1.0),
    dict(nit=14, step=5),
)
ZOOMOUT_PRESETS = {
    "readme": (*_README, dict(area_normalize=False)),
    "readme_unit": (*_README, dict(area_normalize=True)),
    "paper": (
        dict(n_descr=100, descr_type="WKS", k_process=60, k_descr=60, subsample_step=5),
        dict(K=(4, 4), w_descr=1.0, w_lap=1e-2, w_dcomm=1e-1, w_orient=0),
        dict(nit=46, step=1, subsample=1000),
        dict(area_normalize=False),
    ),
}
# method name in tables and the DAG -> preset
ZOOMOUT_METHODS = {"zoomout": "readme", "zoomout_unit": "readme_unit", "zoomout_paper": "paper"}


def zoomout_vertex_map(V_src, F_src, V_tgt, F_tgt, preset: str = "readme") -> np.ndarray:
    """ZoomOut vertex map src -> tgt: ``(n_src,) int64`` vertex ids on the target."""
    from pyFM.functional import FunctionalMapping
    from pyFM.mesh import TriMesh

    if preset not in ZOOMOUT_PRESETS:
        raise ValueError(f"unknown ZoomOut preset {preset!r}; use one of {sorted(ZOOMOUT_PRESETS)}")
    pre, fit, zo, mesh = ZOOMOUT_PRESETS[preset]
    # pyFM's point-to-point map goes from mesh2 to mesh1, so the target is mesh1. Scaling a mesh leaves its
    # vertex numbering, so the vertex map holds for the shapes as given.
    fm = FunctionalMapping(TriMesh(np.asarray(V_tgt, dtype=np.float64), np.asarray(F_tgt), **mesh),
                           TriMesh(np.asarray(V_src, dtype=np.float64), np.asarray(F_src), **mesh))
    with seeded_default_rng(0):
        fm.preprocess(**pre, verbose=False)
        fm.fit(**fit, verbose=False)
        refined = fm.zoomout_refine(**zo, verbose=False)
    return np.asarray(fm.get_p2p(FM=refined), dtype=np.int64)


@contextlib.contextmanager
def seeded_default_rng(seed: int):
    """``np.random.default_rng()`` seeded while pyFM runs. Its farthest-point sampling (zoomout_refine with
    ``subsample``, the paper preset) starts at a vertex of an unseeded generator, and scipy's eigsh (the
    Laplace-Beltrami basis) starts ARPACK from one: the same pair gave maps that disagree on a quarter of the
    vertices from run to run (bench/results/refactor_identical.md)."""
    real = np.random.default_rng

    def seeded(*args, **kwargs):
        unseeded = (not args or args == (None,)) and kwargs.get("seed") is None
        return real(seed) if unseeded else real(*args, **kwargs)

    np.random.default_rng = seeded
    try:
        yield
    finally:
        np.random.default_rng = real


def zoomout_maps(VA, FA, VB, FB, preset: str = "readme") -> dict:
    """Both directions as dense maps; returns the four dense-map arrays plus timings."""
    t0 = time.perf_counter()
    ab = zoomout_vertex_map(VA, FA, VB, FB, preset)
    t1 = time.perf_counter()
    ba = zoomout_vertex_map(VB, FB, VA, FA, preset)
    t2 = time.perf_counter()
    face_ab, bary_ab = vertex_map_to_dense(ab, len(VB), FB)
    face_ba, bary_ba = vertex_map_to_dense(ba, len(VA), FA)
    log.info("ZoomOut (%s) A->B %.1f s, B->A %.1f s", preset, t1 - t0, t2 - t1)
    return {
        "map_ab_face": face_ab,
        "map_ab_bary": bary_ab,
        "map_ba_face": face_ba,
        "map_ba_bary": bary_ba,
        "seconds_ab": t1 - t0,
        "seconds_ba": t2 - t1,
    }


