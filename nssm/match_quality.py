"""Quality of fuzzy matches against ground truth (the paper's supplement, "Tuning DinoVit Matches").

Each match (p on A, q on B) is scored by the geodesic distance on B between q and the ground-truth
image of p, divided by sqrt(area of B). The ground-truth image of a surface point is that of its
nearest corner vertex; vertices without a ground-truth row take the row of the nearest vertex that
has one (FAUST's 5000 rows cover ~3500 of ~5000 vertices).
"""

from __future__ import annotations

import numpy as np

from .metrics import GeodesicSolver


def dense_vertex_truth(VA: np.ndarray, gt_x: np.ndarray, gt_y: np.ndarray) -> np.ndarray:
    """Ground-truth target vertex for every vertex of A ``(nA,) int64`` from rows ``gt_x -> gt_y``."""
    from scipy.spatial import cKDTree

    covered, first = np.unique(gt_x, return_index=True)
    _, nearest = cKDTree(VA[covered]).query(VA)
    return gt_y[first][nearest].astype(np.int64)


def match_errors(VA, FA, VB, FB, src_face, src_bary, tgt_face, tgt_bary, truth_b_of_a: np.ndarray,
                 solver: GeodesicSolver | None = None) -> np.ndarray:
    """Normalised geodesic error of every match ``(k,) float64``."""
    src_vertex = FA[src_face, np.argmax(src_bary, axis=1)]
    solver = solver or GeodesicSolver(VB, FB)
    return solver.point_to_vertex(tgt_face, tgt_bary, truth_b_of_a[src_vertex])


def summarise(errors: np.ndarray, thresholds=(0.05, 0.1, 0.2)) -> dict:
    out = {"n": int(len(errors)), "mean": float(errors.mean()), "median": float(np.median(errors))}
    out.update({f"le_{t:g}": float((errors <= t).mean()) for t in thresholds})
    return out


def pair_match_quality(results_dir, dataset: str, adapter: str, root, src: str, tgt: str) -> dict:
    """Match quality of one pair's lift-matches artifact under ``results_dir/dataset``."""
    from pathlib import Path

    from .artifact import read_artifact
    from .evaluation import load_ground_truth

    base = Path(results_dir) / dataset
    a = read_artifact(base / "shapes" / src / "intake.h5", "intake")
    b = read_artifact(base / "shapes" / tgt / "intake.h5", "intake")
    m = read_artifact(base / "pairs" / src / tgt / "lift-matches.h5", "lift-matches")
    truth = load_ground_truth(adapter, root, src, tgt, a, b)
    dense = dense_vertex_truth(a["vertices"], truth.x, truth.y)
    errors = match_errors(a["vertices"], a["faces"], b["vertices"], b["faces"], m["src_face"], m["src_bary"],
                          m["tgt_face"], m["tgt_bary"], dense)
    result = summarise(errors)
    result["mutual_mean"] = float(errors[m["mutual"]].mean()) if m["mutual"].any() else float("nan")
    result["shift"] = int(m.attrs["shift"])
    return result
