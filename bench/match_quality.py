"""Quality of fuzzy matches against ground truth (the paper's supplement, "Tuning DinoVit Matches").

Each match (p on A, q on B) is scored by the geodesic distance on B between q and the ground-truth
image of p, divided by sqrt(area of B). The ground-truth image of a surface point is that of its
nearest corner vertex; vertices without a ground-truth row take the row of the nearest vertex that
has one (FAUST's 5000 rows cover ~3500 of ~5000 vertices).
"""

from __future__ import annotations

import numpy as np

from nssm.geometry.geodesics import GeodesicSolver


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


def face_weighted_mean(errors: np.ndarray, src_face: np.ndarray) -> float:
    """Mean error over the source faces that have matches, each face's matches averaged first.

    The paper's supplement scores a face-wise map built from the fuzzy matches (one target per source
    face); when a face has several matches and any one of them may be that target, this is the
    expected value of its score. The plain per-match mean weighs faces by how often they are seen.
    """
    errors = np.asarray(errors, dtype=np.float64)
    count = np.bincount(src_face)
    total = np.bincount(src_face, weights=errors)
    seen = count > 0
    return float((total[seen] / count[seen]).mean())


def pair_match_quality(results_dir, dataset: str, adapter: str, root, src: str, tgt: str) -> dict:
    """Match quality of one pair's lift-matches artifact under ``results_dir/dataset``."""
    from pathlib import Path

    from nssm.artifact import read_artifact
    from nssm.evaluation.evaluate import load_ground_truth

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
    result["face_mean"] = face_weighted_mean(errors, m["src_face"])
    result["shift"] = int(m.attrs["shift"])
    return result


def ground_truth_yaw(VA: np.ndarray, VB: np.ndarray, gt_x: np.ndarray, gt_y: np.ndarray, keep: float = 0.4,
                     iterations: int = 10) -> float:
    """Yaw (degrees about +Y) that best takes A onto B through the ground truth rows ``gt_x -> gt_y``.

    "Co-aligned" datasets are not: in faust_r the pose-8 shapes (tr_reg_008, 018, ...) face about
    100 degrees away from the others, and a least-squares fit over all rows is pulled 20-40 degrees
    by the limbs of a different pose. So the fit is trimmed: refit on the ``keep`` share of rows with
    the smallest residuals (the rigid core, torso and head), ``iterations`` times.
    """
    from nssm.matching.matches import trimmed_yaw_fit

    pa, pb = np.asarray(VA, float)[gt_x], np.asarray(VB, float)[gt_y]
    return trimmed_yaw_fit(pa, pb, keep=keep, iterations=iterations)


def ground_truth_yaw_spread(VA: np.ndarray, VB: np.ndarray, gt_x: np.ndarray, gt_y: np.ndarray, yaw_deg: float,
                            n_bands: int = 5) -> float:
    """How far (degrees) the yaws of ``n_bands`` height slices of A (equal row counts, +Y) stray from
    ``yaw_deg``: a twisted pose has no single yaw (faust_r's pose 8 turns the feet about 100 degrees away
    from the head), and "the" yaw of such a pair is only defined up to this spread."""
    from nssm.matching.matches import trimmed_yaw_fit, yaw_difference_deg

    pa, pb = np.asarray(VA, float)[gt_x], np.asarray(VB, float)[gt_y]
    edges = np.quantile(pa[:, 1], np.linspace(0.0, 1.0, n_bands + 1))
    worst = 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (pa[:, 1] >= lo) & (pa[:, 1] <= hi)
        if band.sum() < 3:
            continue
        worst = max(worst, yaw_difference_deg(trimmed_yaw_fit(pa[band], pb[band], keep=1.0, iterations=1), yaw_deg))
    return float(worst)


def yaw_error_deg(shift: int, n_yaw: int, yaw_deg: float) -> float:
    """Angle between the rotation a shift stands for (B = A rotated by -shift steps) and ``yaw_deg``."""
    from nssm.matching.matches import yaw_difference_deg

    return yaw_difference_deg(-shift * 360.0 / n_yaw, yaw_deg)


def nearest_shift(yaw_deg: float, n_yaw: int) -> int:
    """The grid shift closest to a yaw of B relative to A (what a perfect align stage returns)."""
    return int(round(-yaw_deg * n_yaw / 360.0)) % n_yaw
