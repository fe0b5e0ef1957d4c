"""The evaluate stage: any dense map against a dataset's ground truth (Acc, Bij, Inv, curves).

Ground truth is loaded through :mod:`nssm.data.groundtruth` in the dataset's own (input-file) vertex
numbering and translated to intake numbering with the intake artifact's ``vertex_from_input``;
rows whose vertices intake removed are dropped and counted.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nssm.data import groundtruth as gt
from nssm.evaluation import metrics
from nssm.geometry.geodesics import GeodesicSolver
from nssm.data.datasets import ADAPTERS
from nssm.data.datasets import adapter as get_adapter
from nssm.errors import DatasetError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GroundTruth:
    x: np.ndarray  # (k,) int64 vertices of A (intake numbering)
    y: np.ndarray  # (k,) int64 vertices of B
    y_sym: np.ndarray | None  # (k,) int64 symmetric partners on B, if the dataset has them
    n_dropped: int
    shrec19_track: bool = False  # also score in the SHREC'19 track's own normalisation


def load_ground_truth(adapter_name: str, root, src: str, tgt: str, intake_a, intake_b) -> GroundTruth:
    """Ground-truth rows of the pair in intake numbering. ``intake_a/b`` are read intake artifacts."""
    root = Path(root)
    n_a = len(intake_a["vertex_from_input"])
    n_b = len(intake_b["vertex_from_input"])
    y_sym = None
    if adapter_name in ("faust_r", "tosca_noniso"):
        loader = gt.faust_r_gt if adapter_name == "faust_r" else gt.tosca_noniso_gt
        x, y, y_sym = loader(root, src, tgt, n_vertices_x=n_a, n_vertices_y=n_b)
    elif adapter_name == "shrec07":
        x, y, y_sym = gt.shrec07_gt(root, int(src), int(tgt), n_vertices_x=n_a, n_vertices_y=n_b)
    elif adapter_name == "shrec19":
        x, y = gt.shrec19_gt(root, src, tgt, n_vertices_x=n_a, n_vertices_y=n_b)
    elif adapter_name == "toy":
        from nssm.data.meshio import read_mesh

        mesh_b = get_adapter("toy").mesh_path(root, tgt)
        _, F_b_input = read_mesh(mesh_b)
        face, bary = gt.toy_dense_gt(root / f"{src}_to_{tgt}.gt.txt", n_vertices=n_a, n_faces=len(F_b_input))
        x = np.arange(n_a)
        # The dense ground truth is a surface point; evaluate against its nearest face corner.
        y = F_b_input[face, np.argmax(bary, axis=1)]
    elif adapter_name in ADAPTERS and not get_adapter(adapter_name).has_ground_truth:
        raise DatasetError(f"{root}: adapter '{adapter_name}' has no ground truth, so {src} -> {tgt} cannot be "
                           "evaluated -- `snakemake maps` exports its map (pairs/<src>/<tgt>/export/)")
    else:
        raise DatasetError(f"no ground truth loader for adapter '{adapter_name}'")
    to_a, to_b = intake_a["vertex_from_input"], intake_b["vertex_from_input"]
    xa, yb = to_a[x], to_b[y]
    keep = (xa >= 0) & (yb >= 0)
    ys = None
    if y_sym is not None:
        ys = to_b[y_sym]
        keep &= ys >= 0
        ys = ys[keep]
    n_dropped = int((~keep).sum())
    if keep.sum() == 0:
        raise DatasetError(f"{root}: no ground-truth row of {src} -> {tgt} survives intake")
    return GroundTruth(x=xa[keep], y=yb[keep], y_sym=ys, n_dropped=n_dropped,
                       shrec19_track=adapter_name == "shrec19")


def evaluate_maps(VA, FA, VB, FB, map_ab, map_ba, truth: GroundTruth, params: dict) -> dict:
    """All metrics of the map pair; returns the evaluate artifact's arrays and scalar attributes."""
    solver_b = GeodesicSolver(VB, FB, t_coef=metrics.T_COEF)
    use_sym = params["symmetric"] and truth.y_sym is not None
    acc = metrics.accuracy(VB, FB, map_ab, truth.x, truth.y, truth.y_sym if use_sym else None, solver=solver_b)
    bij_vertices = metrics.bijectivity_sample(len(VA), params["bij_max_vertices"])
    bij = metrics.bijectivity(VA, FA, FB, map_ab, map_ba, vertices=bij_vertices)
    inv = metrics.inversions(FA, VB, FB, map_ab)
    thresholds = np.linspace(0.0, params["curve_max"], params["curve_steps"])
    arrays = {
        "gt_source_vertex": truth.x.astype(np.int64),
        "gt_target_vertex": truth.y.astype(np.int64),
        "errors": acc.errors,
        "curve_thresholds": thresholds,
        "curve": metrics.cumulative_curve(acc.errors, thresholds),
        "bij_errors": bij.errors,
        "flipped": np.asarray(inv.flipped, dtype=bool),
    }
    if bij_vertices is not None:
        arrays["bij_vertices"] = bij_vertices
    if use_sym:
        arrays["errors_sym"] = acc.errors_tolerant
        arrays["curve_sym"] = metrics.cumulative_curve(acc.errors_tolerant, thresholds)
    attrs = {
        "acc": float(acc.acc),
        "acc_sym": float(acc.acc_sym) if use_sym else float("nan"),
        "bij": float(bij.bij),
        "inv": float(inv.inv),
        "n_gt_rows": int(len(truth.x)),
        "n_gt_rows_dropped": truth.n_dropped,
        "n_bij_vertices": int(len(bij.vertices)),
    }
    if truth.shrec19_track:  # the track's own normalisation, beside our sqrt(area) one
        attrs["acc_shrec19_track"] = float(metrics.shrec19_track_errors(VB, FB, map_ab, truth.x, truth.y).mean())
    return {"arrays": arrays, "attrs": attrs}


