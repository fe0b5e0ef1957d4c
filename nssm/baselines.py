"""Baselines a user could pick instead of nssm, producing maps in our dense-map format.

ZoomOut (Melzi et al. 2019) through pyFM, set up as the paper compares against it: a 4x4
functional map fitted on WKS descriptors (no landmarks), refined by ZoomOut to 50x50.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from .metrics import vertex_map_to_dense

log = logging.getLogger(__name__)


def zoomout_vertex_map(V_src, F_src, V_tgt, F_tgt, *, k_final: int = 50, subsample: int = 1000) -> np.ndarray:
    """ZoomOut vertex map src -> tgt: ``(n_src,) int64`` vertex ids on the target."""
    from pyFM.functional import FunctionalMapping
    from pyFM.mesh import TriMesh

    # pyFM's point-to-point map goes from mesh2 to mesh1, so the target is mesh1.
    fm = FunctionalMapping(TriMesh(np.asarray(V_tgt), np.asarray(F_tgt)), TriMesh(np.asarray(V_src), np.asarray(F_src)))
    fm.preprocess(n_descr=100, descr_type="WKS", k_process=max(60, k_final + 10), k_descr=60, subsample_step=5, verbose=False)
    fm.fit(K=(4, 4), w_descr=1.0, w_lap=1e-2, w_dcomm=1e-1, w_orient=0, verbose=False)
    refined = fm.zoomout_refine(nit=k_final - 4, step=1, subsample=subsample, verbose=False)
    return np.asarray(fm.get_p2p(FM=refined), dtype=np.int64)


def zoomout_maps(VA, FA, VB, FB, **kwargs) -> dict:
    """Both directions as dense maps; returns the four dense-map arrays plus timings."""
    t0 = time.perf_counter()
    ab = zoomout_vertex_map(VA, FA, VB, FB, **kwargs)
    t1 = time.perf_counter()
    ba = zoomout_vertex_map(VB, FB, VA, FA, **kwargs)
    t2 = time.perf_counter()
    face_ab, bary_ab = vertex_map_to_dense(ab, len(VB), FB)
    face_ba, bary_ba = vertex_map_to_dense(ba, len(VA), FA)
    log.info("ZoomOut A->B %.1f s, B->A %.1f s", t1 - t0, t2 - t1)
    return {
        "map_ab_face": face_ab,
        "map_ab_bary": bary_ab,
        "map_ba_face": face_ba,
        "map_ba_bary": bary_ba,
        "seconds_ab": t1 - t0,
        "seconds_ba": t2 - t1,
    }


def run_zoomout(intake_a, intake_b, out_path, params: dict, code_fingerprint: str = "") -> None:
    from .artifact import StageClock, read_artifact, write_artifact

    clock = StageClock()
    a = read_artifact(intake_a, "intake")
    b = read_artifact(intake_b, "intake")
    result = zoomout_maps(a["vertices"], a["faces"], b["vertices"], b["faces"])
    arrays = {k: v for k, v in result.items() if k.startswith("map_")}
    write_artifact(
        out_path, "baseline-zoomout", arrays, params=params, inputs={"intake_a": intake_a, "intake_b": intake_b},
        attrs={"seconds_ab": result["seconds_ab"], "seconds_ba": result["seconds_ba"]},
        code_fingerprint=code_fingerprint, clock=clock,
    )
