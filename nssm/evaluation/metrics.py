"""Evaluation metrics of dense maps between triangle meshes: Acc, Bij, Inv and error curves.

Conventions used throughout:

* A mesh is ``V (n,3) float64``, ``F (m,3) int64`` (0-based).
* A *surface point* is ``(face id, barycentric coordinates)``.
* A *dense map* X→Y is a pair ``(face (n_X,) int64, bary (n_X,3) float64)``: for every vertex of X,
  the face of Y it lands in and its barycentric coordinates in that face.
* Ground truth (GT) is given as rows of vertex ids (see :mod:`nssm.data.groundtruth`): vertex ``gt_x[r]``
  of X corresponds to vertex ``gt_y[r]`` of Y.

Geodesic errors are normalised by ``sqrt(area)`` of the mesh they are measured on (the BIM / KLF11
protocol the paper cites). Distances come from :class:`GeodesicSolver`: a per-vertex distance field
from the GT vertex (heat method of potpourri3d by default, or libigl's exact MMP geodesics), evaluated
at the predicted surface point by barycentric interpolation. Using the *vertex* as the source is what
makes the metric cheap: one solve serves every GT row that shares that vertex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nssm.geometry.geodesics import GeodesicSolver
from nssm.geometry.triangles import (
    barycentric_interpolate,
    check_surface_points,
    clip_barycentrics,
    face_areas,
    face_normals,
    vertex_normals,
)

#: Heat time step ``t = T_COEF * h²`` of every solver built here. Cone selection (nssm.param.cones)
#: uses 1.0 (potpourri3d's default); 0.5 is kept here because it is what the evaluation measured and
#: reported (see :class:`GeodesicSolver`); unifying the two would change results, so it is left for later.
T_COEF = 0.5

# ----------------------------------------------------------------------------------------------
# Surface points and dense maps
# ----------------------------------------------------------------------------------------------


def identity_map(n_vertices: int, F: np.ndarray):
    """The identity map of a mesh onto itself as a dense map ``(face (n,) int64, bary (n,3) float64)``.

    Every vertex lands on itself: in the first face that uses it, with a one-hot barycentric
    coordinate on its corner. Raises ``ValueError`` if a vertex is used by no face.
    """
    F = np.asarray(F, dtype=np.int64)
    flat = F.ravel()
    slots = np.arange(flat.size)
    first = np.full(n_vertices, -1, dtype=np.int64)
    # Writing in reverse order leaves the *first* occurrence of each vertex in place.
    first[flat[::-1]] = slots[::-1]
    if (first < 0).any():
        raise ValueError(f"{int((first < 0).sum())} vertices are used by no face; they cannot be mapped")
    face = first // 3
    bary = np.zeros((n_vertices, 3))
    bary[np.arange(n_vertices), first % 3] = 1.0
    return face, bary


def vertex_map_to_dense(target_vertex: np.ndarray, n_target_vertices: int, F_target: np.ndarray):
    """Convert a vertex→vertex map (``target_vertex (n,) int``, 0-based ids on the target) to a dense
    map ``(face (n,) int64, bary (n,3) float64)`` on ``F_target``."""
    target_vertex = np.asarray(target_vertex, dtype=np.int64)
    if target_vertex.size and (target_vertex.min() < 0 or target_vertex.max() >= n_target_vertices):
        raise ValueError(
            f"vertex map ids span {target_vertex.min()}..{target_vertex.max()}, "
            f"target has {n_target_vertices} vertices"
        )
    face, bary = identity_map(n_target_vertices, F_target)
    return face[target_vertex], bary[target_vertex]


def _barycentric(P, A, B, C):
    """Barycentric coordinates ``(k,3)`` of points ``P`` w.r.t. triangles ``(A,B,C)`` (all ``(k,3)``),
    computed in the triangle's plane; degenerate triangles fall back to the nearest corner."""
    v0, v1, v2 = B - A, C - A, P - A
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    ok = den > 1e-30 * np.maximum(d00 * d11, 1e-300)
    safe = np.where(ok, den, 1.0)
    w1 = (d11 * d20 - d01 * d21) / safe
    w2 = (d00 * d21 - d01 * d20) / safe
    bary = np.stack([1.0 - w1 - w2, w1, w2], axis=1)
    if not ok.all():
        corners = np.stack([A, B, C], axis=1)[~ok]
        nearest = np.argmin(np.linalg.norm(corners - P[~ok, None, :], axis=2), axis=1)
        bary[~ok] = np.eye(3)[nearest]
    return clip_barycentrics(bary)  # the closest point lies in the triangle: clip round-off, renormalise


def project_to_surface(V: np.ndarray, F: np.ndarray, P: np.ndarray):
    """Closest surface point of each ``P (k,3)`` on the mesh, as ``(face (k,) int64, bary (k,3))``."""
    import igl  # lazy: only projections need it

    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    _, face, closest = igl.point_mesh_squared_distance(np.ascontiguousarray(P, dtype=np.float64), V, F)
    face = np.asarray(face, dtype=np.int64)
    tri = V[F[face]]
    return face, _barycentric(closest, tri[:, 0], tri[:, 1], tri[:, 2])


def compose_maps(V_a, F_a, F_b, map_ab, map_ba, mode: str = "project", rows: np.ndarray | None = None):
    """The round trip A→B→A as a dense map A→A ``(face (n_A,) int64, bary (n_A,3) float64)``; with ``rows``
    (vertex ids of A), only theirs, in that order ``(k,)`` / ``(k,3)``.

    ``map_ab`` is a dense map A→B (rows: vertices of A, faces of ``F_b``) and ``map_ba`` a dense map
    B→A (rows: vertices of B, faces of ``F_a``). The image of an A vertex is a point in a B face
    whose three corners have backward images in three possibly *different* A faces, so barycentric
    coordinates cannot simply be interpolated. Two choices:

    * ``"project"`` (default): interpolate the 3D positions of the three backward images with the
      forward barycentric weights and project the result to the closest point of A. Exact for the
      identity and smooth for continuous maps; where the backward images are far apart (a
      discontinuous backward map) the projection lands somewhere between them, which still gives a
      large round-trip error, as it should.
    * ``"nearest"``: take the backward image of the corner with the largest forward weight. Never
      leaves the surface, but quantises the round trip to B's vertices (error ≈ half an edge of B
      even for a perfect bijection between different meshes).
    """
    n_a, n_b = len(V_a), int(np.asarray(map_ba[0]).shape[0])
    face_ab, bary_ab = check_surface_points(map_ab, n_a, len(F_b), "map_ab")
    face_ba, bary_ba = check_surface_points(map_ba, n_b, len(F_a), "map_ba")
    if rows is not None:  # each row's round trip depends on its own forward image only
        rows = np.asarray(rows, dtype=np.int64)
        face_ab, bary_ab = face_ab[rows], bary_ab[rows]
    if mode == "nearest":
        corners = np.asarray(F_b)[face_ab]  # (k,3) vertices of B around each forward image
        pick = corners[np.arange(len(face_ab)), np.argmax(bary_ab, axis=1)]
        return face_ba[pick], bary_ba[pick]
    if mode == "project":
        back_xyz = barycentric_interpolate(V_a, F_a, face_ba, bary_ba)  # (n_B,3) on A
        q = barycentric_interpolate(back_xyz, np.asarray(F_b), face_ab, bary_ab)
        return project_to_surface(V_a, F_a, q)
    raise ValueError(f"unknown composition mode {mode!r}; use 'project' or 'nearest'")


# ----------------------------------------------------------------------------------------------
# Geodesic distances
# ----------------------------------------------------------------------------------------------


def geodesic_point_to_vertex(V, F, face, bary, vertex, method: str = "heat") -> np.ndarray:
    """One-shot :meth:`GeodesicSolver.point_to_vertex`; returns ``(k,) float64``."""
    return GeodesicSolver(V, F, method=method, t_coef=T_COEF).point_to_vertex(face, bary, vertex)


# ----------------------------------------------------------------------------------------------
# Accuracy, bijectivity, inversions
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AccuracyResult:
    """Geodesic errors of a map against ground-truth rows, normalised by sqrt(area of the target).

    ``errors (r,)``: against the direct GT; ``acc`` their mean. When a symmetric GT was given:
    ``errors_sym (r,)`` against it; ``errors_tolerant = min(errors, errors_sym)`` per row and
    ``acc_sym`` its mean (the SGA18 / BCICP protocol of faust_r and tosca_noniso); ``acc_flip`` =
    min(mean direct, mean symmetric), one choice for the whole map (BIM's ``StatsWithFlip``).
    The symmetric fields are ``None`` otherwise.
    """

    acc: float
    errors: np.ndarray
    acc_sym: float | None = None
    acc_flip: float | None = None
    errors_sym: np.ndarray | None = None
    errors_tolerant: np.ndarray | None = None


def accuracy(
    V_y: np.ndarray,
    F_y: np.ndarray,
    dense_map,
    gt_x: np.ndarray,
    gt_y: np.ndarray,
    gt_y_sym: np.ndarray | None = None,
    *,
    solver: GeodesicSolver | None = None,
) -> AccuracyResult:
    """Acc of a dense map X→Y (``(face (n_X,) int64, bary (n_X,3) float64)`` on ``F_y``).

    ``gt_x (r,) int64`` are vertex ids on X, ``gt_y (r,) int64`` (and optionally ``gt_y_sym``) the
    corresponding vertex ids on Y. Row r's error is the geodesic distance on Y between the image of
    vertex ``gt_x[r]`` and vertex ``gt_y[r]``, divided by sqrt(area(Y)). Pass a prebuilt ``solver``
    for Y to reuse it across maps.
    """
    gt_x = np.asarray(gt_x, dtype=np.int64)
    gt_y = np.asarray(gt_y, dtype=np.int64)
    face = np.asarray(dense_map[0])
    face, bary = check_surface_points(dense_map, len(face), len(F_y), "dense_map")
    if gt_x.shape != gt_y.shape:
        raise ValueError(f"gt_x {gt_x.shape} and gt_y {gt_y.shape} must have the same length")
    if gt_x.size and (gt_x.min() < 0 or gt_x.max() >= len(face)):
        raise ValueError(f"gt_x ids span {gt_x.min()}..{gt_x.max()}, the map has {len(face)} rows")
    solver = solver if solver is not None else GeodesicSolver(V_y, F_y, t_coef=T_COEF)  # not cones' 1.0: see T_COEF
    scale = 1.0 / np.sqrt(face_areas(np.asarray(V_y, dtype=np.float64), np.asarray(F_y)).sum())
    f, b = face[gt_x], bary[gt_x]
    if gt_y_sym is None:
        errors = solver.point_to_vertex(f, b, gt_y) * scale
        return AccuracyResult(acc=float(errors.mean()), errors=errors)
    gt_y_sym = np.asarray(gt_y_sym, dtype=np.int64)
    if gt_y_sym.shape != gt_y.shape:
        raise ValueError(f"gt_y_sym {gt_y_sym.shape} and gt_y {gt_y.shape} must have the same length")
    # One call for both GTs: vertices common to gt_y and gt_y_sym share their solve.
    both = solver.point_to_vertex(np.concatenate([f, f]), np.concatenate([b, b]), np.concatenate([gt_y, gt_y_sym]))
    errors, errors_sym = both[: len(gt_y)] * scale, both[len(gt_y) :] * scale
    tolerant = np.minimum(errors, errors_sym)
    return AccuracyResult(
        acc=float(errors.mean()),
        errors=errors,
        acc_sym=float(tolerant.mean()),
        acc_flip=float(min(errors.mean(), errors_sym.mean())),
        errors_sym=errors_sym,
        errors_tolerant=tolerant,
    )


def bijectivity_sample(n_vertices: int, max_vertices: int, seed: int = 0) -> np.ndarray | None:
    """The source vertices Bij is evaluated on: ``None`` (all of them) when ``n_vertices <= max_vertices`` or
    ``max_vertices`` is 0, else a seeded uniform random subset of ``max_vertices`` ids, sorted ``(k,) int64``.

    Bij is a mean over vertices, so a uniform subset estimates it without bias; what it saves is one
    geodesic solve per vertex (~25 ms each on a 52k-vertex SHREC'19 scan: 22 minutes for all of them).
    """
    if max_vertices <= 0 or n_vertices <= max_vertices:
        return None
    chosen = np.random.default_rng(seed).choice(n_vertices, size=max_vertices, replace=False)
    return np.sort(chosen).astype(np.int64)


@dataclass(frozen=True)
class BijectivityResult:
    """Round-trip errors A→B→A: ``errors (k,)`` per evaluated source vertex ``vertices (k,)``,
    normalised by sqrt(area(A)); ``bij`` is their mean."""

    bij: float
    errors: np.ndarray
    vertices: np.ndarray


def bijectivity(
    V_a: np.ndarray,
    F_a: np.ndarray,
    F_b: np.ndarray,
    map_ab,
    map_ba,
    *,
    mode: str = "project",
    vertices: np.ndarray | None = None,
    solver: GeodesicSolver | None = None,
) -> BijectivityResult:
    """Bij: geodesic distance on A between each vertex and its image under A→B→A, / sqrt(area(A)).

    ``map_ab`` is a dense map A→B on ``F_b``, ``map_ba`` a dense map B→A on ``F_a``; see
    :func:`compose_maps` for ``mode``. ``vertices`` restricts the evaluation to some source vertices
    (default: all; one geodesic solve each, ~2 ms on a 5k-vertex mesh). ``solver`` is one for A.
    """
    vertices = np.arange(len(V_a), dtype=np.int64) if vertices is None else np.asarray(vertices, dtype=np.int64)
    # only the scored vertices' round trips: a 52k-vertex scan scored on 6000 projects 6000 points, not 52k
    face_aa, bary_aa = compose_maps(V_a, F_a, F_b, map_ab, map_ba, mode=mode, rows=vertices)
    solver = solver if solver is not None else GeodesicSolver(V_a, F_a, t_coef=T_COEF)  # not cones' 1.0: see T_COEF
    scale = 1.0 / np.sqrt(face_areas(np.asarray(V_a, dtype=np.float64), np.asarray(F_a)).sum())
    errors = solver.point_to_vertex(face_aa, bary_aa, vertices) * scale
    return BijectivityResult(bij=float(errors.mean()), errors=errors, vertices=vertices)


@dataclass(frozen=True)
class InversionResult:
    """``inv``: fraction of source triangles whose mapped orientation disagrees with the target
    surface; ``flipped (m,) bool`` marks them; ``degenerate (m,) bool`` marks mapped triangles of
    (numerically) zero area, which have no orientation and are not counted as flipped."""

    inv: float
    flipped: np.ndarray
    degenerate: np.ndarray


def inversions(F_x: np.ndarray, V_y: np.ndarray, F_y: np.ndarray, dense_map, *, target_normal: str = "vertex") -> InversionResult:
    """Inv of a dense map X→Y (rows: vertices of X; faces of ``F_y``).

    Each source face's three vertices are mapped to 3D points on Y; the normal of that mapped
    triangle (in the source face's vertex order) is compared with the target surface's normal at
    the three points, summed. The triangle is flipped when the two point into opposite half-spaces
    (the paper: "agreement of the normal of the mapped triangles wrt the faces on which the triangle
    vertices are mapped"). The target normal at a point is, for ``target_normal=``

    * ``"vertex"`` (default): the barycentric interpolation of the area-weighted vertex normals of
      the hit face. A point on a vertex or an edge then has one normal whichever incident face the
      map names; this makes the identity score exactly 0.
    * ``"face"``: the area-weighted normal of the hit face itself (the paper's wording, literally).
      On the LRVD FAUST meshes the identity map then scores 0.2-0.3 %: where a vertex sits on a sharp
      crease, the incident face a map names can face away from the mapped triangle.
    """
    F_x = np.asarray(F_x, dtype=np.int64)
    V_y = np.asarray(V_y, dtype=np.float64)
    F_y = np.asarray(F_y, dtype=np.int64)
    face, bary = check_surface_points(dense_map, len(np.asarray(dense_map[0])), len(F_y), "dense_map")
    if F_x.size and F_x.max() >= len(face):
        raise ValueError(f"F_x uses vertex {F_x.max()} but the map has only {len(face)} rows")
    P = barycentric_interpolate(V_y, F_y, face, bary)
    mapped_normal = face_normals(P, F_x)  # of the mapped triangles, in the source faces' vertex order
    face_normal = face_normals(V_y, F_y)  # length = 2·area
    if target_normal == "vertex":
        vertex_normal = vertex_normals(V_y, F_y, unit=False)
        point_normal = barycentric_interpolate(vertex_normal, F_y, face, bary)  # (n_X,3)
    elif target_normal == "face":
        point_normal = face_normal[face]
    else:
        raise ValueError(f"unknown target_normal {target_normal!r}; use 'vertex' or 'face'")
    normal_there = point_normal[F_x].sum(axis=1)  # (m,3)
    # "Zero area" relative to the target's typical triangle: a collapsed image (e.g. three vertices
    # sent to one vertex) has no orientation to disagree with.
    tiny = 1e-10 * np.mean(np.linalg.norm(face_normal, axis=1))
    degenerate = (np.linalg.norm(mapped_normal, axis=1) <= tiny) | (np.linalg.norm(normal_there, axis=1) <= tiny)
    flipped = (np.einsum("ij,ij->i", mapped_normal, normal_there) < 0) & ~degenerate
    return InversionResult(inv=float(flipped.mean()) if len(F_x) else 0.0, flipped=flipped, degenerate=degenerate)


def cumulative_curve(errors: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Fraction ``(t,) float64`` of ``errors (r,)`` that are ≤ each of ``thresholds (t,)``."""
    errors = np.sort(np.asarray(errors, dtype=np.float64).ravel())
    thresholds = np.asarray(thresholds, dtype=np.float64)
    if errors.size == 0:
        return np.zeros(thresholds.shape)
    return np.searchsorted(errors, thresholds, side="right") / errors.size


def shrec19_track_errors(V_y: np.ndarray, F_y: np.ndarray, dense_map, x: np.ndarray, y: np.ndarray,
                         chunk: int = 256) -> np.ndarray:
    """SHREC'19's own errors (its ``1_compute_curves.m``, data README section 3): ``(k,) float64``.

    The map's image of each row's source vertex ``x[k]`` is snapped to its nearest face corner
    ``p_k`` (the track scores vertex maps); ``e_k = D(p_k, y[k]) / max D(P, Q)`` with ``D`` the
    Dijkstra distance on Y's edge graph (Euclidean where disconnected) and the per-pair, method-
    dependent denominator taken over the unique predicted vertices P and ground-truth vertices Q.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    from nssm.geometry.topology import undirected_edges

    V_y = np.asarray(V_y, dtype=np.float64)
    F_y = np.asarray(F_y, dtype=np.int64)
    face, bary = check_surface_points(dense_map, len(np.asarray(dense_map[0])), len(F_y), "dense_map")
    x, y = np.asarray(x, dtype=np.int64), np.asarray(y, dtype=np.int64)
    p = F_y[face[x], np.argmax(bary[x], axis=1)]
    e, _ = undirected_edges(F_y)
    length = np.linalg.norm(V_y[e[:, 0]] - V_y[e[:, 1]], axis=1)
    graph = coo_matrix((length, (e[:, 0], e[:, 1])), shape=(len(V_y), len(V_y))).tocsr()
    P, Q = np.unique(p), np.unique(y)
    q_index = np.searchsorted(Q, y)
    pair_distance = np.empty(len(x))
    diameter = 0.0
    for start in range(0, len(Q), chunk):
        sources = Q[start : start + chunk]
        D = dijkstra(graph, directed=False, indices=sources)
        far = ~np.isfinite(D)
        if far.any():
            r, c = np.nonzero(far)
            D[r, c] = np.linalg.norm(V_y[sources[r]] - V_y[c], axis=1)
        diameter = max(diameter, float(D[:, P].max()))
        rows = np.flatnonzero((q_index >= start) & (q_index < start + len(sources)))
        pair_distance[rows] = D[q_index[rows] - start, p[rows]]
    return pair_distance / diameter if diameter > 0 else np.zeros(len(x))
