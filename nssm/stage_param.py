"""The cone-selection and cut-slim stages: artifacts around :mod:`nssm.cones`, :mod:`nssm.cut`
and :mod:`nssm.param`."""

from __future__ import annotations

import json
import logging

import numpy as np

log = logging.getLogger(__name__)


def run_cone_selection(intake_a, intake_b, matches_path, out_path, params: dict, code_fingerprint: str = ""):
    from .artifact import StageClock, read_artifact, write_artifact
    from .cones import select_cones

    clock = StageClock()
    a = read_artifact(intake_a, "intake", fields=["vertices", "faces"])
    b = read_artifact(intake_b, "intake", fields=["vertices", "faces"])
    m = read_artifact(matches_path, "lift-matches", fields=["src_face", "tgt_face"])
    cones = select_cones(a["vertices"], a["faces"], b["vertices"], b["faces"], m["src_face"], m["tgt_face"],
                         n_cones=params["n_cones"], tau=params["tau"], tau_step=params["tau_step"],
                         tau_min=params["tau_min"])
    arrays = {
        "vertices_a": np.asarray(cones.vertices_a, dtype=np.int64),
        "vertices_b": np.asarray(cones.vertices_b, dtype=np.int64),
        "faces_a": np.asarray(cones.faces_a, dtype=np.int64),
        "faces_b": np.asarray(cones.faces_b, dtype=np.int64),
        "counts": np.asarray(cones.counts, dtype=np.int64),
        "separation": np.asarray(cones.separation, dtype=np.float64),
        "separation_a": np.asarray(cones.separation_a, dtype=np.float64),
        "separation_b": np.asarray(cones.separation_b, dtype=np.float64),
    }
    write_artifact(out_path, "cone-selection", arrays, params=params,
                   inputs={"intake_a": intake_a, "intake_b": intake_b, "matches": matches_path},
                   attrs={"centre": int(cones.centre), "tau": float(cones.tau), "tau_requested": float(cones.tau_requested),
                          "tau_lowered": bool(cones.tau_lowered), "n_candidates": int(cones.n_candidates)},
                   code_fingerprint=code_fingerprint, clock=clock)
    if cones.tau_lowered:
        log.warning("tau lowered from %.3g to %.3g to find 3 separated cones", cones.tau_requested, cones.tau)
    log.info("cones A %s, B %s, centre %d, min separation %.3f", arrays["vertices_a"].tolist(),
             arrays["vertices_b"].tolist(), cones.centre, cones.min_separation())
    return cones


def run_cut_slim(intake_path, cones_path, side: str, out_path, params: dict, code_fingerprint: str = ""):
    from .artifact import StageClock, read_artifact, write_artifact
    from .cut import cut_to_square
    from .param import parameterise

    clock = StageClock()
    mesh = read_artifact(intake_path, "intake", fields=["vertices", "faces"])
    cones = read_artifact(cones_path, "cone-selection")
    cone_vertices = cones["vertices_a"] if side == "A" else cones["vertices_b"]
    centre = int(cones.attrs["centre"])
    cut = cut_to_square(mesh["vertices"], mesh["faces"], cone_vertices, centre)
    param = parameterise(cut, max_iters=params["slim_max_iterations"], rel_tol=params["slim_rel_tol"],
                         soft_p=params["slim_soft_p"], tutte_reweight_iterations=params["tutte_reweight_iterations"])
    report = param.report.as_dict()
    arrays = {
        "uv": np.asarray(param.uv, dtype=np.float64),
        "xyz": np.asarray(cut.V, dtype=np.float64) * param.scale,
        "faces": np.asarray(cut.F, dtype=np.int64),
        "vertex_origin": np.asarray(cut.vertex_origin, dtype=np.int64),
        "boundary": np.asarray(cut.boundary, dtype=np.int64),
        "corners": np.asarray(cut.corners, dtype=np.int64),
        "twins": np.asarray(cut.twins, dtype=np.int64),
        "twin_pivot": np.asarray(cut.twin_pivot, dtype=np.float64),
        "twin_angle": np.asarray(cut.twin_angle, dtype=np.float64),
    }
    write_artifact(out_path, "cut-slim", arrays, params=params, inputs={"intake": intake_path, "cones": cones_path},
                   attrs={"side": side, "C": float(param.scale), "centre": centre,
                          "cones": json.dumps(np.asarray(cone_vertices).tolist()),
                          "n_flipped": int(report["n_flipped"]), "fallback": bool(report["fallback"]),
                          "report_json": json.dumps(report, default=float)},
                   code_fingerprint=code_fingerprint, clock=clock)
    log.info("side %s: %d cut vertices, %d flipped, SLIM %d iterations, fallback %s, symmetric Dirichlet %.3g",
             side, len(arrays["uv"]), report["n_flipped"], report["slim_iterations"], report["fallback"],
             report["symmetric_dirichlet"])
    return param
