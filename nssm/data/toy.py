"""A deterministic toy shape pair with exact dense ground truth: ``creature_A`` and ``creature_B``.

The pair exists so that every stage can be tested end to end on CPU in seconds, against a
correspondence that is known everywhere rather than at a few landmarks.

Construction (all of it analytic, so the ground truth does not depend on any matching):

* **A** is the star-shaped surface ``P(u) = S * r(u) * u`` over unit directions ``u``: a unit
  sphere plus smooth radial bumps for head, one ear, tail and four legs, then a diagonal
  anisotropic scale ``S``. A radial graph over the sphere is an embedded genus-0 surface by
  construction. The ear and the tail sit on the +Z side, so A is *not* mirror symmetric
  under ``z -> -z`` and a left/right flipped map is measurably wrong.
* **B** is ``pose(A)``: a smooth ambient deformation (the body stretched ~1.3x along X, head
  nodded and turned, tail lifted, legs swung). It is not an isometry.
* Both surfaces are sampled through one shared sphere parameterisation: an icosphere mapped
  by ``P`` is remeshed isotropically into a uniform reference mesh whose vertices get exact
  sphere coordinates; ``pose`` of that mesh is the reference of B. Each output mesh is an
  independent isotropic remesh of its reference, and every output vertex is then snapped
  onto the exact surface through its (reference face, barycentric) sphere coordinate, so
  each vertex of A or B knows its exact ``u``.
* Ground truth A->B of vertex ``a = P(u)`` is ``pose(a)`` projected onto mesh B (closest
  point, as face id and barycentrics); B->A of vertex ``b = pose(P(u))`` is ``P(u)``
  projected onto mesh A. The projection distance is the construction residual.

Frames: +Y is up, legs point to -Y, the head to +X, so the creature's right side is +Z
(right = forward x up).
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from nssm.errors import DatasetError
from nssm.data.meshio import write_off
from nssm.geometry.topology import mesh_report, signed_volume, surface_area
from nssm.geometry.triangles import barycentric_interpolate, clip_barycentrics, unit_rows

NAME_A = "creature_A"
NAME_B = "creature_B"

# Diagonal scale applied after the radial map: elongates the body along X, flattens it in Z.
SCALE = np.array([1.35, 1.0, 0.85])

# Radial bumps (direction on the unit sphere, height, width). A bump adds
# ``height * exp(-((1 - u.d) / width)**2)`` to the radius: a flat-topped, smooth limb.
# ``1 - u.d`` is ~ angle**2 / 2, so a width w gives a limb of angular radius ~ sqrt(2 w).
_LIMBS = (
    ("head", (1.0, 0.5, 0.0), 0.85, 0.035),
    ("ear", (0.75, 0.85, 0.28), 0.4, 0.01),  # one ear only, on the right (+Z): breaks the mirror symmetry
    ("tail", (-1.0, 0.3, 0.32), 1.1, 0.009),  # tail bends right (+Z): breaks the mirror symmetry
    ("leg_front_right", (0.35, -1.0, 0.45), 1.1, 0.012),
    ("leg_front_left", (0.35, -1.0, -0.45), 1.1, 0.012),
    ("leg_back_right", (-0.35, -1.0, 0.45), 1.1, 0.012),
    ("leg_back_left", (-0.35, -1.0, -0.45), 1.1, 0.012),
)

# Sampling of the shared parameterisation: icosphere level, then the uniform reference
# mesh's edge length (world units, ~13k vertices) and remeshing iterations.
_ICOSPHERE_SUBDIVISIONS = 5
_REFERENCE_EDGE_LENGTH = 0.045
_REFERENCE_ITERATIONS = 6
_OUTPUT_ITERATIONS = 10


def creature_radius(U: np.ndarray) -> np.ndarray:
    """Radius ``r(u)`` of the creature before scaling; ``U (n,3) float64`` unit vectors -> ``(n,) float64``."""
    U = np.asarray(U, dtype=np.float64)
    r = np.ones(len(U))
    for _, direction, height, width in _LIMBS:
        s = (1.0 - U @ unit_rows(np.asarray(direction, dtype=np.float64), 0.0)) / width
        r += height * np.exp(-s * s)
    return r


def creature_surface(U: np.ndarray) -> np.ndarray:
    """Exact point ``P(u) = SCALE * r(u) * u`` of shape A; ``U (n,3) float64`` unit -> ``(n,3) float64``."""
    U = np.asarray(U, dtype=np.float64)
    return U * creature_radius(U)[:, None] * SCALE


def _smootherstep(t: np.ndarray) -> np.ndarray:
    """C2 ramp from 0 (t <= 0) to 1 (t >= 1), so bends have continuous curvature."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * t * (t * (6.0 * t - 15.0) + 10.0)


def _bend(X: np.ndarray, pivot, axis, degrees: float, weight: np.ndarray) -> np.ndarray:
    """Rotate each point about ``axis`` through ``pivot`` by ``degrees * weight`` (Rodrigues)."""
    a = unit_rows(np.asarray(axis, dtype=np.float64), 0.0)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    angle = np.radians(degrees) * weight
    R = np.eye(3) + np.sin(angle)[:, None, None] * K + (1.0 - np.cos(angle))[:, None, None] * (K @ K)
    pivot = np.asarray(pivot, dtype=np.float64)
    return pivot + np.einsum("nij,nj->ni", R, X - pivot)


def pose(X: np.ndarray) -> np.ndarray:
    """The smooth ambient deformation taking shape A to shape B; ``X (n,3) float64`` -> ``(n,3) float64``.

    Steps, each a smooth map of R^3 applied to the output of the previous one:
    stretch X by ``x + 0.48 tanh(x / 1.2)`` (1.4x at the body centre, ~1.05x at the ends;
    monotone, hence injective), nod the head down 30 deg and turn it 25 deg to +Z, lift the
    tail 35 deg, swing the front legs 15 deg forward and the back legs 15 deg backward. The
    rotation angles ramp in with C2 weights along the limb, so the map stays smooth; its
    Jacobian determinant stays positive on the creature (tested), and the embedding of the
    result is checked by :func:`make_toy_pair`.
    """
    X = np.array(X, dtype=np.float64, copy=True)
    X[:, 0] = X[:, 0] + 0.48 * np.tanh(X[:, 0] / 1.2)
    head = _smootherstep((X[:, 0] - 1.3) / 0.9)
    X = _bend(X, (1.3, 0.4, 0.0), (0.0, 0.0, 1.0), -30.0, head)
    X = _bend(X, (1.3, 0.4, 0.0), (0.0, 1.0, 0.0), -25.0, head)
    # the tail pivot lies beyond the body's rear end (x ~ -1.73), so only the tail turns
    tail = _smootherstep((-1.9 - X[:, 0]) / 1.0)
    X = _bend(X, (-1.9, 0.35, 0.3), (0.0, 0.0, 1.0), -35.0, tail)
    below_hips = _smootherstep((-0.6 - X[:, 1]) / 1.4)
    front = 1.0 / (1.0 + np.exp(-X[:, 0] / 0.25))
    X = _bend(X, (0.75, -0.55, 0.0), (0.0, 0.0, 1.0), 15.0, below_hips * front)
    X = _bend(X, (-0.75, -0.55, 0.0), (0.0, 0.0, 1.0), -15.0, below_hips * (1.0 - front))
    return X


# --------------------------------------------------------------------------- mesh helpers


def closest_points(P: np.ndarray, V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest point on mesh ``(V (n,3) float64, F (m,3) int64)`` of each query ``P (k,3) float64``.

    Returns ``face (k,) int64``, ``bary (k,3) float64`` (clipped to >= 0 and renormalised to sum
    to 1, so they are valid even where the closest point lies on an edge) and the Euclidean
    distance ``(k,) float64`` from each query to the point ``bary`` describes.
    """
    import igl  # lazy: only generation and tests need libigl

    P = np.ascontiguousarray(P, dtype=np.float64)
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    _, face, C = igl.point_mesh_squared_distance(P, V, F)
    T = V[F[face]]
    bary = igl.barycentric_coordinates(C, np.ascontiguousarray(T[:, 0]), np.ascontiguousarray(T[:, 1]),
                                       np.ascontiguousarray(T[:, 2]))
    bary = clip_barycentrics(bary)
    dist = np.linalg.norm(barycentric_interpolate(V, F, face, bary) - P, axis=1)
    return face.astype(np.int64), bary, dist


def self_intersecting_faces(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Mask ``(m,) bool`` of faces that intersect a non-adjacent face (MeshLab's exact test)."""
    import pymeshlab  # lazy

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int32)))
    ms.compute_selection_by_self_intersections_per_face()
    return ms.current_mesh().face_selection_array().astype(bool)


def _isotropic_remesh(V, F, edge_length: float, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    import pymeshlab  # lazy

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int32)))
    # featuredeg=180: the surface is smooth, so no edge may be treated as a crease to keep
    with _one_meshlab_thread(pymeshlab):
        ms.meshing_isotropic_explicit_remeshing(
            iterations=iterations, targetlen=pymeshlab.PureValue(edge_length), featuredeg=180.0
        )
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


@contextmanager
def _one_meshlab_thread(pymeshlab):
    """MeshLab's meshing filters run OpenMP loops (pymeshlab's own libgomp): one thread, so the shipped pair is
    made again exactly (a full test run under load once made 2484 vertices for A instead of 2506, not
    reproduced in 17 reruns; one thread reproduces the shipped files). A later full run made 2484 again with
    this pin, inside the test process; fresh processes never have, so the regeneration test runs make_toy.py."""
    import ctypes

    try:
        gomp = ctypes.CDLL(str(Path(pymeshlab.__file__).parent / "lib" / "libgomp.so.1"))
    except OSError:  # a build without its own OpenMP runtime: nothing to pin
        yield
        return
    before = gomp.omp_get_max_threads()
    gomp.omp_set_num_threads(1)
    try:
        yield
    finally:
        gomp.omp_set_num_threads(before)


def remesh_to_vertex_count(V: np.ndarray, F: np.ndarray, n_vertices: int,
                           iterations: int = _OUTPUT_ITERATIONS) -> tuple[np.ndarray, np.ndarray]:
    """Isotropic remesh of ``(V (n,3) float64, F (m,3) int64)`` to about ``n_vertices`` vertices.

    The target edge length starts from the equilateral estimate (a closed mesh has ~2 faces per
    vertex) and is corrected once by the observed count, since the remesher's density depends
    on curvature too. Output vertices lie on the input surface (MeshLab reprojects them).
    """
    edge = np.sqrt(2.0 * surface_area(V, F) / (np.sqrt(3.0) * n_vertices))
    V1, F1 = _isotropic_remesh(V, F, edge, iterations)
    edge *= np.sqrt(len(V1) / n_vertices)
    return _isotropic_remesh(V, F, edge, iterations)


def _sphere_coordinates(P, V_ref, F_ref, U_ref) -> np.ndarray:
    """Sphere coordinates ``(k,3)`` of points ``P`` lying on a reference mesh with known vertex ``U_ref``.

    Interpolating ``u`` over the reference face (instead of projecting ``P`` radially) keeps the
    snap short on the limbs' steep sides, where a radial ray runs almost along the surface.
    """
    face, bary, _ = closest_points(P, V_ref, F_ref)
    return unit_rows(barycentric_interpolate(U_ref, F_ref, face, bary), 0.0)


def check_closed_genus0(V: np.ndarray, F: np.ndarray, name: str) -> dict:
    """Raise :class:`DatasetError` unless ``(V, F)`` is a closed, connected, edge-manifold,
    consistently outward-oriented genus-0 mesh without degenerate or duplicate faces.

    Returns the :func:`nssm.geometry.topology.mesh_report` dict.
    """
    rep = mesh_report(V, F, area_tolerance=1e-12 * surface_area(V, F))
    wanted = {"n_components": 1, "n_boundary_edges": 0, "n_nonmanifold_edges": 0, "n_nonmanifold_vertices": 0,
              "n_unreferenced_vertices": 0, "n_degenerate_faces": 0, "n_duplicate_faces": 0,
              "n_orientation_conflicts": 0, "euler_characteristic": 2, "genus": 0}
    wrong = {k: rep[k] for k, v in wanted.items() if rep[k] != v}
    if wrong:
        raise DatasetError(f"{name}: not a clean closed genus-0 mesh: {wrong}")
    if signed_volume(V, F) <= 0:
        raise DatasetError(f"{name}: faces are oriented inwards (signed volume {signed_volume(V, F):.3g})")
    return rep


def min_face_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Smallest interior angle of each face in degrees, ``(m,) float64``."""
    T = np.asarray(V)[F]
    angles = []
    for k in range(3):
        a = T[:, (k + 1) % 3] - T[:, k]
        b = T[:, (k + 2) % 3] - T[:, k]
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.min(angles, axis=0)


# --------------------------------------------------------------------------- the pair


def _check_embedded(V, F, name: str) -> None:
    n_bad = int(self_intersecting_faces(V, F).sum())
    if n_bad:
        raise DatasetError(f"{name}: {n_bad} faces intersect other faces; the pose folds the surface")


def _angle_deg(U1: np.ndarray, U2: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", unit_rows(np.asarray(U1, dtype=np.float64), 0.0), unit_rows(np.asarray(U2, dtype=np.float64), 0.0)), -1.0, 1.0)))


def _shuffle(V, F, U, seed: int):
    """Renumber vertices and faces with a fixed seed, so that vertex ids of A and B, which
    descend from one reference connectivity, carry no hint of the correspondence."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(V))  # new vertex k is old vertex perm[k]
    old_to_new = np.empty_like(perm)
    old_to_new[perm] = np.arange(len(perm))
    F = old_to_new[F][rng.permutation(len(F))]
    return V[perm], F, U[perm]


def make_toy_pair(n_vertices_a: int = 2500, n_vertices_b: int = 3000) -> dict:
    """Build the toy pair and its ground truth in both directions (deterministic, ~10 s).

    Returns a dict of plain arrays:

    * ``V_A (nA,3) float64``, ``F_A (mA,3) int64``, ``U_A (nA,3) float64`` (exact sphere
      coordinates of A's vertices, ``V_A == creature_surface(U_A)``); same for ``_B``, where
      ``V_B == pose(creature_surface(U_B))``.
    * ``gt_A_to_B_face (nA,) int64``, ``gt_A_to_B_bary (nA,3) float64``: the point of mesh B
      corresponding to each vertex of A; ``gt_B_to_A_face``, ``gt_B_to_A_bary`` likewise.
    * ``stats``: dict of plain ints and floats (counts, min angles, residuals normalised by
      sqrt(target area), max sphere-coordinate drift of the projections in degrees).

    Raises :class:`DatasetError` if any mesh fails the closed/genus-0/embedding checks.
    """
    import trimesh  # lazy

    ico = trimesh.creation.icosphere(subdivisions=_ICOSPHERE_SUBDIVISIONS)
    U_ico = unit_rows(np.asarray(ico.vertices, dtype=np.float64), 0.0)
    F_ico = np.asarray(ico.faces, dtype=np.int64)
    V_ico = creature_surface(U_ico)

    # Uniform reference mesh with exact sphere coordinates: the icosphere image has slivers on
    # the limbs' steep sides, which a pose would bend into overlaps; a remeshed one does not.
    V_tmp, F_ref = _isotropic_remesh(V_ico, F_ico, _REFERENCE_EDGE_LENGTH, _REFERENCE_ITERATIONS)
    U_ref = _sphere_coordinates(V_tmp, V_ico, F_ico, U_ico)
    VA_ref = creature_surface(U_ref)
    VB_ref = pose(VA_ref)
    for V_, name in ((VA_ref, "reference of A"), (VB_ref, "reference of B")):
        check_closed_genus0(V_, F_ref, name)
        _check_embedded(V_, F_ref, name)

    # Independent remeshes, then snap every vertex onto the exact surface via its sphere coordinate.
    V_A, F_A = remesh_to_vertex_count(VA_ref, F_ref, n_vertices_a)
    U_A = _sphere_coordinates(V_A, VA_ref, F_ref, U_ref)
    V_B, F_B = remesh_to_vertex_count(VB_ref, F_ref, n_vertices_b)
    U_B = _sphere_coordinates(V_B, VB_ref, F_ref, U_ref)
    V_A, F_A, U_A = _shuffle(V_A, F_A, U_A, seed=1)
    V_B, F_B, U_B = _shuffle(V_B, F_B, U_B, seed=2)
    V_A = creature_surface(U_A)
    V_B = pose(creature_surface(U_B))
    for V_, F_, name in ((V_A, F_A, NAME_A), (V_B, F_B, NAME_B)):
        check_closed_genus0(V_, F_, name)
        _check_embedded(V_, F_, name)

    # Ground truth: the exact partner of each vertex, projected onto the other mesh.
    face_ab, bary_ab, res_ab = closest_points(pose(V_A), V_B, F_B)
    face_ba, bary_ba, res_ba = closest_points(creature_surface(U_B), V_A, F_A)
    # A projection could in principle land on a nearby but wrong part (another leg); the
    # sphere coordinate interpolated at the projected point must agree with the exact one.
    drift_ab = _angle_deg(barycentric_interpolate(U_B, F_B, face_ab, bary_ab), U_A)
    drift_ba = _angle_deg(barycentric_interpolate(U_A, F_A, face_ba, bary_ba), U_B)
    if max(drift_ab.max(), drift_ba.max()) > 5.0:
        raise DatasetError(f"ground truth projection jumped: sphere-coordinate drift up to "
                           f"{max(drift_ab.max(), drift_ba.max()):.2f} deg")

    root_a, root_b = np.sqrt(surface_area(V_A, F_A)), np.sqrt(surface_area(V_B, F_B))
    stats = {
        "n_vertices_A": len(V_A), "n_faces_A": len(F_A), "n_vertices_B": len(V_B), "n_faces_B": len(F_B),
        "n_vertices_reference": len(VA_ref),
        "sqrt_area_A": root_a, "sqrt_area_B": root_b,
        "min_angle_deg_A": float(min_face_angles(V_A, F_A).min()),
        "min_angle_deg_B": float(min_face_angles(V_B, F_B).min()),
        "residual_A_to_B_mean": float(res_ab.mean() / root_b), "residual_A_to_B_max": float(res_ab.max() / root_b),
        "residual_B_to_A_mean": float(res_ba.mean() / root_a), "residual_B_to_A_max": float(res_ba.max() / root_a),
        "sphere_drift_deg_max": float(max(drift_ab.max(), drift_ba.max())),
    }
    return {
        "V_A": V_A, "F_A": F_A, "U_A": U_A, "V_B": V_B, "F_B": F_B, "U_B": U_B,
        "gt_A_to_B_face": face_ab, "gt_A_to_B_bary": bary_ab,
        "gt_B_to_A_face": face_ba, "gt_B_to_A_bary": bary_ba,
        "stats": stats,
    }


# --------------------------------------------------------------------------- files


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_correspondence(path, face: np.ndarray, bary: np.ndarray, source: str, target: str) -> None:
    """Write a dense point-to-surface map ``source -> target`` as text, atomically.

    Line 1 is a ``#`` comment naming the columns; then line ``i + 2`` is ``face b0 b1 b2`` for
    vertex ``i`` of ``source``: a 0-based face of ``target`` and barycentrics (``%.17g``).
    :func:`nssm.data.groundtruth.toy_dense_gt` reads it back.
    """
    face = np.asarray(face, dtype=np.int64)
    bary = np.asarray(bary, dtype=np.float64)
    lines = [f"# face b0 b1 b2: for each vertex of {source} (in order), the corresponding point on {target} "
             f"as a 0-based face id of {target} and barycentric coordinates of that face's 3 vertices"]
    lines += [f"{f} {b0:.17g} {b1:.17g} {b2:.17g}" for f, (b0, b1, b2) in zip(face, bary)]
    _atomic_write_text(Path(path), "\n".join(lines) + "\n")


def write_toy_pair(pair: dict, out_dir) -> list[Path]:
    """Write the pair from :func:`make_toy_pair` into ``out_dir``; returns the written paths.

    Files: ``creature_A.off``, ``creature_B.off``, ``creature_A_to_creature_B.gt.txt``,
    ``creature_B_to_creature_A.gt.txt`` and ``pairs.txt`` (one line ``creature_A<TAB>creature_B``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{NAME_A}.off", out / f"{NAME_B}.off", out / f"{NAME_A}_to_{NAME_B}.gt.txt",
             out / f"{NAME_B}_to_{NAME_A}.gt.txt", out / "pairs.txt"]
    write_off(paths[0], pair["V_A"], pair["F_A"])
    write_off(paths[1], pair["V_B"], pair["F_B"])
    write_correspondence(paths[2], pair["gt_A_to_B_face"], pair["gt_A_to_B_bary"], NAME_A, NAME_B)
    write_correspondence(paths[3], pair["gt_B_to_A_face"], pair["gt_B_to_A_bary"], NAME_B, NAME_A)
    _atomic_write_text(paths[4], f"{NAME_A}\t{NAME_B}\n")
    return paths
