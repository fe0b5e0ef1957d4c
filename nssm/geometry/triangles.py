"""Per-triangle geometry shared by every stage: normals, areas, unit vectors, barycentric interpolation.

A mesh is ``V (n,3) float64``, ``F (m,3) int64``; a surface point is ``(face id, barycentric
coordinates)`` with ``point = sum_i bary_i V[F[face, i]]``. These functions keep the exact
floating-point operations of the code they replaced (callers rely on bit-identical results), so
do not "simplify" an expression here without checking every caller.
"""

from __future__ import annotations

import numpy as np


def face_normals(V: np.ndarray, F: np.ndarray, unit: bool = False, floor: float | None = None) -> np.ndarray:
    """Normal of each face, ``(m,3)``: ``cross(V[F1] - V[F0], V[F2] - V[F0])`` (counter-clockwise = outward).

    By default unnormalised (length = twice the face's area). ``unit=True`` normalises it with
    :func:`unit_rows` and ``floor`` (``None``: degenerate faces get a zero normal).
    """
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return unit_rows(n, floor) if unit else n


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area of each face, ``(m,) float64``."""
    return 0.5 * np.linalg.norm(face_normals(V, F), axis=1)


def signed_areas(uv: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed area of each triangle of a 2D layout ``uv (n,2)``, ``(m,) float64`` (positive = counter-clockwise)."""
    a, b, c = uv[F[:, 0]], uv[F[:, 1]], uv[F[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def unit_rows(x: np.ndarray, floor: float | None = 1e-300) -> np.ndarray:
    """``x`` with each row (last axis) divided by its Euclidean length; a new array.

    ``floor``: divide by ``max(length, floor)``, so zero rows stay zero (``0.0``: plain division,
    zero rows become NaN); ``None``: rows of zero (or NaN) length become zero rows.
    """
    length = np.linalg.norm(x, axis=-1, keepdims=True)
    if floor is None:
        return np.divide(x, length, out=np.zeros_like(x), where=length > 0)
    return x / np.maximum(length, floor)


def vertex_normals(V, F, unit: bool = True) -> np.ndarray:
    """Area-weighted vertex normals ``(n,3) float64``: the sum of the unnormalised normals of the
    incident faces, unit length when ``unit`` (zero for vertices of no face)."""
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    face_normal = face_normals(V, F)
    normals = np.zeros_like(V)
    for k in range(3):
        np.add.at(normals, F[:, k], face_normal)
    return unit_rows(normals, None) if unit else normals


def barycentric_interpolate(values: np.ndarray, F: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Per-vertex ``values (n,d)`` at surface points ``face (k,) int``, ``bary (k,3)``: ``(k,d)``.

    With ``values = V`` these are the points' 3D positions; with UVs, colours or normals, their
    interpolation.
    """
    return np.einsum("kj,kjd->kd", bary, np.asarray(values)[F[face]])


def check_surface_points(points, n_rows: int, n_faces: int, name: str = "map"):
    """Validate surface points (or a dense map) ``points = (face, bary)``: ``face (n_rows,)`` integer
    ids below ``n_faces``, ``bary (n_rows,3)``. Returns ``(face int64, bary float64)``; raises ``ValueError``."""
    face, bary = points
    face = np.asarray(face)
    bary = np.asarray(bary, dtype=np.float64)
    if face.shape != (n_rows,) or bary.shape != (n_rows, 3):
        raise ValueError(
            f"{name}: expected face ({n_rows},) and bary ({n_rows},3), got {face.shape} and {bary.shape}"
        )
    if not np.issubdtype(face.dtype, np.integer):
        raise ValueError(f"{name}: face ids must be integers, got dtype {face.dtype}")
    if n_rows and (face.min() < 0 or face.max() >= n_faces):
        raise ValueError(f"{name}: face ids span {face.min()}..{face.max()}, target has {n_faces} faces")
    return face.astype(np.int64, copy=False), bary


def clip_barycentrics(bary: np.ndarray, floor: float | None = None) -> np.ndarray:
    """Barycentrics ``(k,3)`` projected onto their triangle: negatives clipped to 0, rows renormalised
    to sum 1 (divided by ``max(sum, floor)`` when ``floor`` is given, so all-zero rows stay zero)."""
    bary = np.clip(bary, 0.0, None)
    total = bary.sum(axis=1, keepdims=True)
    return bary / (total if floor is None else np.maximum(total, floor))
