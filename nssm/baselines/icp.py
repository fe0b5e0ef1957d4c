"""The ICP baseline, "nearest neighbour after our alignment" as the paper compares against it.

A is rotated about +Y by the yaw the align stage chose, rigidly registered to B by ICP
(``trimesh.registration.icp``: point-to-point, rotation + translation, optionally a uniform scale),
then every vertex of A goes to its closest point on B's surface and every vertex of B to its
closest point on registered A, as (face, barycentric): the dense-map format evaluate reads.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from nssm.geometry.rotations import rot_y

log = logging.getLogger(__name__)


def alignment_rotation(yaw_deg_of_b: float) -> np.ndarray:
    """``(3,3)`` rotation that turns A into B's pose according to the align artifact.

    The align stage's convention (nssm/matching/matches.py): view i of A shows the side view i + shift of B
    shows, i.e. B is A rotated about +Y by ``yaw_deg_of_b = (-shift mod n_yaw) * 360 / n_yaw`` degrees,
    with the renderer's rotation ``Ry`` (nssm.geometry.rotations.rot_y), so ``A @ R.T`` overlays B.
    """
    return rot_y(float(yaw_deg_of_b))


def _mean_nn_distance(P: np.ndarray, Q: np.ndarray) -> float:
    from scipy.spatial import cKDTree

    return float(cKDTree(Q).query(P, k=1)[0].mean())


def icp_maps(VA, FA, VB, FB, *, yaw_deg: float = 0.0, scale: bool = False, max_iterations: int = 50,
             threshold: float = 1e-7) -> dict:
    """ICP baseline maps A -> B and B -> A (the dense-map arrays) plus the registration.

    A is rotated by ``alignment_rotation(yaw_deg)``, then registered to B's vertices by
    ``trimesh.registration.icp`` (point-to-point, no reflection, rotation + translation, a uniform
    scale when ``scale``). Each registered vertex of A goes to its closest point on B's surface and
    each vertex of B to its closest point on registered A, as (face, barycentric).
    """
    from trimesh.registration import icp

    from nssm.evaluation.metrics import project_to_surface

    VA, VB = np.asarray(VA, dtype=np.float64), np.asarray(VB, dtype=np.float64)
    initial = np.eye(4)
    initial[:3, :3] = alignment_rotation(yaw_deg)
    t0 = time.perf_counter()
    aligned = VA @ initial[:3, :3].T
    before = _mean_nn_distance(aligned, VB)
    matrix, registered, cost = icp(VA, VB, initial=initial, threshold=threshold, max_iterations=max_iterations,
                                   reflection=False, translation=True, scale=scale)
    after = _mean_nn_distance(registered, VB)
    face_ab, bary_ab = project_to_surface(VB, FB, registered)
    face_ba, bary_ba = project_to_surface(registered, FA, VB)
    seconds = time.perf_counter() - t0
    factor = float(np.cbrt(np.linalg.det(matrix[:3, :3])))
    log.info("ICP: yaw %.1f deg, mean closest-vertex distance %.4f after the alignment -> %.4f after ICP "
             "(scale %.3f), %.1f s", yaw_deg, before, after, factor, seconds)
    return {
        "map_ab_face": face_ab,
        "map_ab_bary": bary_ab,
        "map_ba_face": face_ba,
        "map_ba_bary": bary_ba,
        "transform": np.asarray(matrix, dtype=np.float64),
        "distance_aligned": before,
        "distance_registered": after,
        "cost": float(cost),
        "scale": factor,
        "seconds": seconds,
    }


