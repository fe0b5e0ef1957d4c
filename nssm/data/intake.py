"""Mesh intake: validate, repair what is safe (and record it), normalise; refuse the rest.

:func:`intake_mesh` is the per-shape first step of the pipeline. Every repair is listed in the
result with a count, and vertex/face index maps back to the input file are kept, so ground-truth
vertex ids of the datasets stay usable and every result can be mapped back to the user's
coordinates through ``transform_inverse``.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from nssm.geometry import topology
from nssm.errors import InputMeshError

log = logging.getLogger(__name__)

# Above this many faces intake warns with an estimate of what the run will cost; below the other it
# warns that the shape is too coarse for the renders and features (the tests' small spheres are fine).
LARGE_MESH_FACES = 200_000
SMALL_MESH_FACES = 100
# Measured on 10k-face FAUST shapes (docs/resources.md, 2 cores): the seconds of the stages whose cost
# grows with the mesh (intake, render-views, vit-features, lift-matches, cut-slim x2, evaluate) and
# the largest stage peak (lift-matches / vit-features); the estimate scales both linearly.
_SECONDS_PER_10K_FACES = 78.0
_PEAK_MB_PER_10K_FACES = 470.0

_UP_AXES = {
    "+Y": np.eye(3),
    "-Y": np.diag([1.0, -1.0, -1.0]),
    "+Z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # z -> y, y -> -z
    "-Z": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "+X": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),  # x -> y
    "-X": np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]),
}


@dataclass
class IntakeResult:
    vertices: np.ndarray  # (n,3) float64, normalised
    faces: np.ndarray  # (m,3) int64
    input_vertex_index: np.ndarray  # (n,) int64, -1 for vertices added by repairs
    input_face_index: np.ndarray  # (m,) int64, -1 for faces added by repairs
    vertex_from_input: np.ndarray  # (n_input,) int64, -1 for removed vertices
    transform: np.ndarray  # (4,4) input -> normalised
    scale: float
    area: float
    repairs: list[dict] = field(default_factory=list)
    report_input: dict = field(default_factory=dict)
    report: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    up_axis: str = "+Y"  # the axis rotated onto +Y (auto and match resolved)
    up_axis_rule: str = "configured"  # configured, auto (longest side) or match (best fit to a reference shape)
    up_axis_scores: dict = field(default_factory=dict)  # match only: signed axis -> best-buddy count
    stood_up: bool = False  # turned by stand_upright (intake.upright) after the up axis was applied

    @property
    def C(self) -> float:
        """sqrt(4/area): scales the mesh to the area of the square [-1,1]^2."""
        return float(np.sqrt(4.0 / self.area))


class _Work:
    """Mesh under repair, with index maps to the input file kept in step."""

    def __init__(self, V, F):
        self.V = V
        self.F = F
        self.vertex_origin = np.arange(len(V), dtype=np.int64)  # current vertex -> input vertex
        self.face_origin = np.arange(len(F), dtype=np.int64)
        self.vertex_from_input = np.arange(len(V), dtype=np.int64)  # input vertex -> current vertex
        self.repairs: list[dict] = []
        # edges (input vertex ids, sorted) of the degenerate faces dropped: the holes they leave are intake's
        self.dropped_degenerate_edges: set[tuple[int, int]] = set()
        self.n_dropped_degenerate = 0

    def record(self, repair: str, count: int, detail: str) -> None:
        self.repairs.append({"repair": repair, "count": int(count), "detail": detail})
        log.info("repair %s: %s", repair, detail)

    def keep_faces(self, keep: np.ndarray) -> None:
        self.F = self.F[keep]
        self.face_origin = self.face_origin[keep]

    def remap_vertices(self, new_index: np.ndarray, n_new: int) -> None:
        """Apply ``current vertex -> new vertex`` (``-1`` = removed); the new vertex inherits the
        input origin of the first current vertex mapped to it."""
        self.F = new_index[self.F]
        order = np.flatnonzero(new_index >= 0)
        origin = np.full(n_new, -1, dtype=np.int64)
        # reversed so that the first (lowest) current vertex wins for merged groups
        origin[new_index[order[::-1]]] = self.vertex_origin[order[::-1]]
        V_new = np.zeros((n_new, 3))
        V_new[new_index[order[::-1]]] = self.V[order[::-1]]
        self.V, self.vertex_origin = V_new, origin
        valid = self.vertex_from_input >= 0
        self.vertex_from_input[valid] = new_index[self.vertex_from_input[valid]]


def intake_mesh(V, F, path, params: dict, reference=None) -> IntakeResult:
    """Validate, repair and normalise one mesh.

    ``V (n,3) float64``, ``F (m,3) int64`` as read from ``path`` (used in messages only).
    ``params`` is the resolved ``intake`` config section. ``reference``: ``(V, F)`` of another
    shape's intake result, which ``up_axis: match`` orients this one to (without one, match is auto).
    Raises :class:`InputMeshError`.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    work = _Work(V.copy(), F.copy())
    finite = np.isfinite(V).all(axis=1)
    report_input = {"n_vertices": int(len(V)), "n_faces": int(len(F)), "n_nonfinite_vertices": int((~finite).sum())}

    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    bad = np.flatnonzero(~finite & used)
    if len(bad):
        raise InputMeshError(
            path,
            f"{len(bad)} vertices used by faces have NaN or infinite coordinates (first: vertex {bad[0]})",
            "fix or re-export the mesh; such vertices cannot be repaired safely",
        )
    report_input.update(topology.mesh_report(np.where(finite[:, None], V, 0.0), F))

    _remove_unreferenced(work, "unreferenced or non-finite vertices")
    diag = float(np.linalg.norm(work.V.max(0) - work.V.min(0)))
    if diag == 0.0:
        raise InputMeshError(path, "all vertices coincide", "the mesh is degenerate")
    warnings = _size_warnings(path, min(len(F), params["decimate_to"]) if params["decimate_to"] else len(F))
    # one tolerance for "degenerate" everywhere: the faces dropped, the faces hole filling adds, the final check
    area_tolerance = params["degenerate_area_tolerance"] * diag**2
    _merge_duplicate_vertices(work, params["merge_tolerance"] * diag)
    _drop_degenerate_faces(work, area_tolerance)
    _drop_duplicate_faces(work)
    _remove_unreferenced(work, "vertices left unused by dropped faces")
    if params.get("split_non_manifold_vertices", True):
        _split_non_manifold_vertices(work)  # before the component check: a split can part two sheets
    _components(work, path, params["keep_largest_component"])
    _check_manifold(work, path)
    # Orientation first: hole filling orients new faces from their neighbours.
    _consistent_orientation(work, path, params["fix_orientation"])
    _close_holes(work, path, params["close_holes_max_edges"], area_tolerance)
    _outward(work, path, params["fix_orientation"])
    if params["decimate_to"] and len(work.F) > params["decimate_to"]:
        _decimate(work, path, int(params["decimate_to"]), diag)
        _check_manifold(work, path)
        _consistent_orientation(work, path, params["fix_orientation"])
        _outward(work, path, params["fix_orientation"])

    report = topology.mesh_report(work.V, work.F, area_tolerance)
    if report["genus"] != 0:
        raise InputMeshError(
            path,
            f"the mesh has genus {report['genus']}, but nssm maps genus-0 surfaces only",
            "use a genus-0 mesh (close handles, e.g. by remeshing a filled version)",
        )
    if report["n_degenerate_faces"]:
        raise InputMeshError(
            path,
            f"{report['n_degenerate_faces']} degenerate faces (area <= intake.degenerate_area_tolerance x "
            "diagonal^2) remain after repair",
            "remesh the input",
        )

    # Normalise: rotate the given up axis onto +Y, centre the bounding box, longest side 1.
    configured = params["up_axis"]
    up_scores: dict = {}
    if configured == "match" and reference is not None:
        up_axis, up_scores = match_up_axis(work.V, work.F, *reference, int(params["up_match_samples"]))
        up_warning, rule = None, "match"
    else:
        # match without a reference: the first shape of its group in the pair list, which the others follow
        rule = "auto" if configured in ("auto", "match") else "configured"
        up_axis, up_warning = resolve_up_axis(work.V, "auto" if rule == "auto" else configured, path)
    if up_warning:
        log.warning("%s", up_warning)
        warnings.append(up_warning)
    Vn, transform, scale = _rotate_and_normalise(work.V, _UP_AXES[up_axis])
    area = topology.surface_area(Vn, work.F)
    return IntakeResult(
        vertices=Vn,
        faces=work.F,
        input_vertex_index=work.vertex_origin,
        input_face_index=work.face_origin,
        vertex_from_input=work.vertex_from_input,
        transform=transform,
        scale=scale,
        area=area,
        repairs=work.repairs,
        report_input=report_input,
        report=report,
        warnings=warnings,
        up_axis=up_axis,
        up_axis_rule=rule,
        up_axis_scores=up_scores,
    )


def _rotate_and_normalise(V: np.ndarray, R: np.ndarray):
    """``V`` turned by ``R``, its bounding box centred and its longest side scaled to 1: ``(vertices, transform
    (4,4) of the step, scale)``."""
    rotated = V @ R.T
    lo, hi = rotated.min(0), rotated.max(0)
    centre = 0.5 * (lo + hi)
    scale = 1.0 / float((hi - lo).max())
    transform = np.eye(4)
    transform[:3, :3] = scale * R
    transform[:3, 3] = -scale * centre
    return scale * (rotated - centre), transform, scale


def rotation_onto_y(axis: np.ndarray) -> np.ndarray:
    """The least rotation ``(3,3)`` that takes the unit vector ``axis`` onto +Y (a half turn about +X where
    ``axis`` points down)."""
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    y = np.array([0.0, 1.0, 0.0])
    c = float(a @ y)
    if c < -1 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(a, y)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def stand_upright(result: IntakeResult, axis: np.ndarray) -> IntakeResult:
    """``result`` turned by the least rotation that takes ``axis`` (in its normalised coordinates: a person's
    feet-to-head direction, :func:`nssm.views.pose.body_axis`) onto +Y, then normalised again (bounding box
    centred, longest side 1); ``transform`` composes both steps, vertex and face numbering are kept."""
    V, step, scale = _rotate_and_normalise(result.vertices, rotation_onto_y(axis))
    return dataclasses.replace(result, vertices=V, transform=step @ result.transform, scale=result.scale * scale,
                               area=topology.surface_area(V, result.faces), stood_up=True)


def stand_up_a_person(result: IntakeResult, params: dict, repo=None, threads: int = 1):
    """``intake.upright``: ``(result, attrs)``, the result turned by :func:`nssm.data.intake.stand_upright`
    where the pose model finds a person whose body axis is tilted more than ``upright_min_tilt_deg`` from +Y;
    ``attrs`` are the intake artifact's ``upright_*``. ``repo``: the folder the model path is relative to."""
    import json

    from nssm.views.pose import PoseLandmarker, body_axis, resolve_upright

    rule, model_path = resolve_upright(params, repo)
    attrs = {"upright_rule": rule, "upright_turned": False, "upright_axis_json": "null",
             "upright_tilt_deg": float("nan"), "upright_median_score": 0.0, "upright_n_usable": 0}
    if rule == "off":
        return result, attrs
    landmarker = PoseLandmarker(model_path, threads=threads, key="intake.upright")
    found = body_axis(result.vertices, result.faces, landmarker, params["upright_n_yaw"],
                      min_usable=params["upright_min_landmarks"])
    axis = found["axis"]
    attrs.update(upright_axis_json=json.dumps(None if axis is None else [round(float(x), 6) for x in axis]),
                 upright_tilt_deg=found["tilt_deg"], upright_median_score=found["median_score"],
                 upright_n_usable=found["n_usable"])
    if axis is None:
        log.info("upright: no person's axis found (median pose score %.2f; %d landmarks usable, %d of the head and "
                 "shoulders, %d of the legs): left as it is", found["median_score"], found["n_usable"], found["n_top"],
                 found["n_bottom"])
        return result, attrs
    if found["tilt_deg"] <= params["upright_min_tilt_deg"]:
        log.info("upright: the body's axis is %.0f degrees from up: left as it is", found["tilt_deg"])
        return result, attrs
    settled = any("intake.up_axis" in text for text in result.warnings)
    log.warning("upright: the body's axis %s is %.0f degrees from up (more than intake.upright_min_tilt_deg %g): "
                "the shape is turned to stand the person up%s", np.round(axis, 2).tolist(), found["tilt_deg"],
                params["upright_min_tilt_deg"],
                " (this settles the warning above about the configured up axis: nothing to set)" if settled else "")
    attrs["upright_turned"] = True
    return stand_upright(result, axis), attrs


def match_up_axis(V, F, reference_V, reference_F, n_samples: int = 1500) -> tuple[str, dict]:
    """The signed input axis of ``(V, F)`` to rotate onto +Y so that the shape stands like the reference.

    ``reference_*``: an intake result (normalised, +Y up). Each of the six signed axes is scored by
    surface alignment's count of joint best buddies ([WKS, position, normal], the best of 20 yaws about
    +Y): a shape lying on its side or upside down relative to the reference keeps its WKS but loses the
    position and normal terms. On SHREC'07's 15 genus-0 BIM pairs this picks, for every pair, the axis whose
    tilt against the landmarks' rigid fit is smallest (0.1-30 degrees), where the longest side (auto) is
    off by 84-180 degrees on 6 pairs (bench/results/up_match_shrec07.md). Returns ``(axis, {axis: count})``.
    """
    from nssm.config import section_defaults
    from nssm.matching.matches import surface_alignment, surface_samples
    from nssm.views.features import wave_kernel_signature

    # align's surface criterion and vit-features' WKS at their defaults (read from the schema, so they cannot
    # drift apart): the axis chosen here is the one align would score best
    align, vit, views = section_defaults("align"), section_defaults("vit_features"), section_defaults("render_views")

    def samples(V, F):
        V = np.asarray(V, np.float64)
        lo, hi = V.min(0), V.max(0)
        Vn = (V - 0.5 * (lo + hi)) / float((hi - lo).max())  # intake's normalisation, for any axis order
        wks = wave_kernel_signature(Vn, F, vit["embedded_n_eigenpairs"], vit["embedded_n_descriptors"])
        return surface_samples(Vn, F, wks, n_samples)

    ref, own = samples(reference_V, reference_F), samples(V, F)
    scores = {}
    for axis, R in _UP_AXES.items():
        turned = {"points": own["points"] @ R.T, "normals": own["normals"] @ R.T, "descriptor": own["descriptor"]}
        counts = surface_alignment(ref, turned, views["n_yaw"], align["surface_position_weight"],
                                   align["surface_normal_weight"], 0)[0]
        scores[axis] = int(counts.max())
    best = max(scores, key=lambda a: (scores[a], -list(_UP_AXES).index(a)))
    ranked = sorted(scores.values(), reverse=True)
    log.info("up axis %s matches the reference best (best buddies per axis: %s; margin %.2f)", best,
             ", ".join(f"{a} {c}" for a, c in scores.items()), ranked[0] / max(ranked[1], 1))
    return best, scores


def longest_axis(V: np.ndarray) -> str:
    """``"+X"``, ``"+Y"`` or ``"+Z"``: the axis of the longest bounding-box side of ``V (n,3)``."""
    return "+" + "XYZ"[int(np.argmax(np.ptp(np.asarray(V, np.float64), axis=0)))]


def resolve_up_axis(V: np.ndarray, configured: str, path) -> tuple[str, str | None]:
    """The up axis intake rotates onto +Y, and a warning when the configured one looks wrong.

    ``auto`` takes the axis of the longest bounding-box side, pointing the positive way: right for
    every standing figure of the bundled datasets whose up axis is unknown per shape (all 12 SHREC'19
    dev scans, head up along +Y or +Z; FAUST's 50 along +Y), wrong for poses with spread limbs (6 of
    TOSCA's 24 shapes are longest along x): a dataset with one known up axis should say it.
    A configured axis whose bounding-box side is under half the longest gets a warning: a standing
    figure would then be lying on its side.
    """
    if configured == "auto":
        return longest_axis(V), None
    ext = np.ptp(np.asarray(V, np.float64), axis=0)
    side = ext["XYZ".index(configured[1])]
    if side < 0.5 * ext.max():
        return configured, (
            f"{path}: the configured up axis {configured} spans {side / ext.max():.2f} of the longest bounding-box "
            f"side ({longest_axis(V)}): if the shape stands upright, set intake.up_axis (per dataset: "
            "datasets.<name>.overrides.intake.up_axis) to its up axis, or to auto (the longest side)")
    return configured, None


def _size_warnings(path, n_faces: int) -> list[str]:
    """Warnings (also logged) for a mesh far larger or smaller than nssm is made for."""
    warnings = []
    if n_faces > LARGE_MESH_FACES:
        k = n_faces / 10_000
        warnings.append(
            f"{path}: {n_faces} faces is a large mesh: expect roughly {k * _SECONDS_PER_10K_FACES / 60:.0f} min of "
            f"stage time per shape and pair on 2 cores and up to {k * _PEAK_MB_PER_10K_FACES / 1024:.1f} GB of memory "
            "in a stage (extrapolated linearly from 10k-face shapes); decimating to ~20k-50k faces is usually "
            "enough: set intake.decimate_to (e.g. 50000; the maps stay in the input file's numbering)")
    elif n_faces < SMALL_MESH_FACES:
        warnings.append(
            f"{path}: only {n_faces} faces: the renders and features resolve little of so coarse a shape, and "
            "the map can be no finer than its triangles; remesh it finer if you can "
            "(pymeshlab: meshing_isotropic_explicit_remeshing, meshing_surface_subdivision_loop)")
    for text in warnings:
        log.warning("%s", text)
    return warnings


def _remove_unreferenced(work: _Work, why: str) -> None:
    used = np.zeros(len(work.V), dtype=bool)
    used[work.F.ravel()] = True
    n_unused = int((~used).sum())
    if n_unused:
        new_index = np.full(len(work.V), -1, dtype=np.int64)
        new_index[used] = np.arange(used.sum())
        work.remap_vertices(new_index, int(used.sum()))
        work.record("remove_vertices", n_unused, f"removed {n_unused} {why}")


def _merge_duplicate_vertices(work: _Work, tolerance: float) -> None:
    """Merge coincident vertices, but only where that repairs the surface.

    Coincident vertices are a defect when they split a surface (an OBJ exported per material,
    seams of a UV atlas): the mesh then has boundary edges that merging closes. On a mesh that is
    already a closed edge-manifold they are distinct points of the surface that happen to touch
    (FAUST remeshes have such pairs), and merging them would create non-manifold edges; they are
    left alone. A merge that does not reduce the boundary or adds non-manifold edges is not applied.
    """
    _, counts_before = topology.undirected_edges(work.F)
    boundary_before = int((counts_before == 1).sum())
    nonmanifold_before = int((counts_before > 2).sum())
    if boundary_before == 0:
        return
    if tolerance > 0:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        pairs = cKDTree(work.V).query_pairs(tolerance, output_type="ndarray")
        n = len(work.V)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else None
        labels = connected_components(graph, directed=False)[1] if graph is not None else np.arange(n)
    else:
        labels = np.unique(work.V, axis=0, return_inverse=True)[1].ravel()
    # Renumber groups in order of their first vertex, so vertex order is stable.
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))
    new_index = order[inverse.ravel()].astype(np.int64)
    n_new = len(first)
    if n_new < len(work.V):
        merged_faces = new_index[work.F]
        degenerate = (merged_faces[:, 0] == merged_faces[:, 1]) | (merged_faces[:, 1] == merged_faces[:, 2]) | (
            merged_faces[:, 2] == merged_faces[:, 0])
        _, counts_after = topology.undirected_edges(merged_faces[~degenerate])
        if int((counts_after == 1).sum()) >= boundary_before or int((counts_after > 2).sum()) > nonmanifold_before:
            log.info("coincident vertices left unmerged: merging would not close the surface")
            return
        merged = len(work.V) - n_new
        work.remap_vertices(new_index, n_new)
        work.record("merge_vertices", merged, f"merged {merged} duplicate vertices (tolerance {tolerance:.3g})")


def _drop_degenerate_faces(work: _Work, area_tolerance: float) -> None:
    bad = topology.degenerate_faces(work.V, work.F, area_tolerance)
    if bad.any():
        key = np.sort(work.F, axis=1)
        flat = work.F[bad & (key[:, 0] != key[:, 1]) & (key[:, 1] != key[:, 2])]  # three vertices, ~zero area
        for a, b in np.concatenate([flat[:, [0, 1]], flat[:, [1, 2]], flat[:, [2, 0]]]):
            oa, ob = int(work.vertex_origin[a]), int(work.vertex_origin[b])
            work.dropped_degenerate_edges.add((min(oa, ob), max(oa, ob)))
        work.n_dropped_degenerate += int(bad.sum())
        work.keep_faces(~bad)
        work.record("drop_degenerate_faces", bad.sum(), f"dropped {int(bad.sum())} degenerate faces")


def _drop_duplicate_faces(work: _Work) -> None:
    duplicate = topology.duplicate_faces(work.F)
    if duplicate.any():
        key = np.sort(work.F, axis=1)
        # A triangle present twice with opposite orientations is a zero-volume membrane, not a
        # repeated face; keeping either copy would be a guess, so both go and the hole check follows.
        groups = {}
        for i, k in enumerate(map(tuple, key)):
            groups.setdefault(k, []).append(i)
        keep = np.ones(len(work.F), dtype=bool)
        n_opposite = 0
        for members in groups.values():
            if len(members) < 2:
                continue
            orient = [_orientation_sign(work.F[i]) for i in members]
            if len(set(orient)) > 1:
                keep[members] = False
                n_opposite += 1
            else:
                keep[members[1:]] = False
        work.keep_faces(keep)
        detail = f"dropped {int((~keep).sum())} duplicate faces"
        if n_opposite:
            detail += f" ({n_opposite} triangles appeared with both orientations; all their copies were dropped)"
        work.record("drop_duplicate_faces", (~keep).sum(), detail)


def _orientation_sign(face) -> int:
    """+1 / -1 for the cyclic order of a triangle's vertex ids (even / odd permutation of sorted)."""
    a, b, c = face
    return 1 if (a < b < c) or (b < c < a) or (c < a < b) else -1


def _components(work: _Work, path, keep_largest: bool) -> None:
    n_comp, labels = topology.vertex_components(len(work.V), work.F)
    if n_comp <= 1:
        return
    face_label = labels[work.F[:, 0]]
    areas = topology.face_areas(work.V, work.F)
    comp_area = np.bincount(face_label, weights=areas, minlength=n_comp)
    if not keep_largest:
        raise InputMeshError(
            path,
            f"the mesh has {n_comp} connected components (face counts {sorted(np.bincount(face_label).tolist(), reverse=True)})",
            "set intake.keep_largest_component: true to keep the largest, or split the file",
        )
    largest = int(np.argmax(comp_area))
    keep = face_label == largest
    work.keep_faces(keep)
    dropped = n_comp - 1
    _remove_unreferenced(work, "vertices of dropped components")
    work.record(
        "keep_largest_component",
        dropped,
        f"kept the largest of {n_comp} components ({comp_area[largest] / comp_area.sum():.1%} of the area), "
        f"dropped {int((~keep).sum())} faces",
    )


def _split_non_manifold_vertices(work: _Work) -> None:
    """Give every extra fan of a non-manifold vertex its own copy of the vertex (as MeshLab's
    meshing_repair_non_manifold_vertices does): two sheets that touch at a point become two. The
    copies keep the input vertex as their origin; the input vertex maps to the first copy. Genus and
    closedness are checked afterwards as for any mesh (SHREC'19 scans 29 and 34 touch themselves at
    the vertex of a doubly-oriented triangle: split, they are closed genus-0 surfaces)."""
    bad = topology.non_manifold_vertices(len(work.V), work.F)
    if not len(bad):
        return
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    F = work.F.copy()
    new_vertices, new_origin = [], []
    n = len(work.V)
    for v in bad:
        faces = np.flatnonzero((F == v).any(axis=1))
        # faces of v's umbrella are linked when they share a spoke edge (v, w)
        spokes = {}
        for k, f in enumerate(faces):
            for w in F[f]:
                if w != v:
                    spokes.setdefault(int(w), []).append(k)
        a = [ks[i] for ks in spokes.values() for i in range(len(ks) - 1)]
        b = [ks[i + 1] for ks in spokes.values() for i in range(len(ks) - 1)]
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(faces), len(faces)))
        n_fans, labels = connected_components(graph, directed=False)
        for fan in range(1, n_fans):
            copy = n + len(new_vertices)
            rows = faces[labels == fan]
            F[rows] = np.where(F[rows] == v, copy, F[rows])
            new_vertices.append(work.V[v])
            new_origin.append(work.vertex_origin[v])
    work.V = np.vstack([work.V, np.asarray(new_vertices)])
    work.F = F
    work.vertex_origin = np.concatenate([work.vertex_origin, np.asarray(new_origin, dtype=np.int64)])
    work.record("split_non_manifold_vertices", len(new_vertices),
                f"split {len(bad)} non-manifold vertices (first: input vertex {int(work.vertex_origin[bad[0]])}) into "
                f"{len(bad) + len(new_vertices)} copies, one per fan of faces around it")


def _check_manifold(work: _Work, path) -> None:
    edges, counts = topology.undirected_edges(work.F)
    n_bad = int((counts > 2).sum())
    # vertex ids in messages are the input file's (repairs before this check may have renumbered)
    if n_bad:
        a, b = work.vertex_origin[edges[counts > 2][0]]
        raise InputMeshError(
            path,
            f"the mesh is not edge-manifold: {n_bad} edges are shared by more than two faces "
            f"(first: between input vertices {a} and {b})",
            "repair it first (MeshLab/pymeshlab: meshing_repair_non_manifold_edges), then check the result",
        )
    bad_vertices = topology.non_manifold_vertices(len(work.V), work.F)
    if len(bad_vertices):
        raise InputMeshError(
            path,
            f"the mesh has {len(bad_vertices)} non-manifold vertices (first: input vertex "
            f"{work.vertex_origin[bad_vertices[0]]}), where surface sheets touch",
            "repair it first (MeshLab/pymeshlab: meshing_repair_non_manifold_vertices)",
        )


_SLIVER_HINT = ("filling such a hole re-creates the degenerate face: remesh the input around it (MeshLab/pymeshlab: "
                "meshing_remove_t_vertices, or meshing_merge_close_vertices for needles), or lower "
                "intake.degenerate_area_tolerance if the faces are thin but valid")


def _close_holes(work: _Work, path, max_edges: int, area_tolerance: float) -> None:
    loops = topology.boundary_loops(work.F)
    if not loops:
        return
    sizes = sorted((len(loop) for loop in loops), reverse=True)
    # holes whose every edge was an edge of a degenerate face intake dropped: intake made them
    made = [loop for loop in loops if all(
        tuple(sorted((int(work.vertex_origin[a]), int(work.vertex_origin[b])))) in work.dropped_degenerate_edges
        for a, b in zip(loop, np.roll(loop, -1)))]
    made_note = (f" ({len(made)} of them left by the {work.n_dropped_degenerate} degenerate (near-zero-area) faces "
                 "intake dropped)" if made else "")
    other = sorted((len(loop) for loop in loops if not any(loop is m for m in made)), reverse=True)
    if max_edges <= 0 or sizes[0] > max_edges:
        what = f"the mesh is open: {len(loops)} holes with {sizes} boundary edges{made_note}"
        if not other:
            hint = _SLIVER_HINT
        elif max_edges <= 0:
            hint = (f"set intake.close_holes_max_edges >= {other[0]} to fill them (recorded as a repair), or close "
                    "them yourself")
        else:
            hint = f"the largest exceeds intake.close_holes_max_edges = {max_edges}; raise it or close the holes yourself"
        if made and other:
            hint += f"; for the holes of dropped degenerate faces: {_SLIVER_HINT}"
        raise InputMeshError(path, what, hint)
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=work.V, face_matrix=work.F.astype(np.int32)))
    n_faces = len(work.F)
    ms.meshing_close_holes(maxholesize=int(max_edges) + 1, newfaceselected=False, selfintersection=False)
    mesh = ms.current_mesh()
    V2 = np.asarray(mesh.vertex_matrix(), dtype=np.float64)
    F2 = np.asarray(mesh.face_matrix(), dtype=np.int64)
    # pymeshlab keeps existing vertices and faces in order and appends the new faces; check it,
    # because the index maps rely on it.
    if len(V2) != len(work.V) or not np.array_equal(F2[:n_faces], work.F) or not np.allclose(V2, work.V):
        raise InputMeshError(path, "hole filling changed existing vertices or faces", "close the holes yourself")
    added = len(F2) - n_faces
    bad = topology.degenerate_faces(V2, F2[n_faces:], area_tolerance)
    if bad.any():
        raise InputMeshError(
            path,
            f"hole filling would add {int(bad.sum())} degenerate faces (area <= intake.degenerate_area_tolerance x "
            "diagonal^2)" + (f", filling {len(made)} holes left by the degenerate faces intake dropped" if made else ""),
            _SLIVER_HINT if made else "close the holes yourself (e.g. MeshLab), or remesh the input",
        )
    work.F = F2
    work.face_origin = np.concatenate([work.face_origin, np.full(added, -1, dtype=np.int64)])
    remaining = topology.boundary_loops(work.F)
    if remaining:
        raise InputMeshError(
            path, f"{len(remaining)} holes remain open after hole filling", "close the holes yourself (e.g. MeshLab)"
        )
    work.record("close_holes", len(loops), f"closed {len(loops)} holes with {sizes} boundary edges by adding {added} faces")


def _decimate(work: _Work, path, target_faces: int, diag: float) -> None:
    """Quadric edge collapse (pymeshlab) of the repaired mesh down to ``target_faces``, topology kept, every
    vertex left where the input file has it (no optimal placement), so that each kept vertex is one of the
    input's; an input vertex the collapse removed stands for its nearest kept vertex (``vertex_from_input``),
    and a face that is not one of the input's gets ``input_face_index`` -1 (the export projects images on such
    faces onto the input surface)."""
    import pymeshlab
    from scipy.spatial import cKDTree

    n_before = len(work.F)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(work.V, work.F))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=target_faces, preservetopology=True,
                                                preservenormal=True, optimalplacement=False, planarquadric=True,
                                                autoclean=True)
    mesh = ms.current_mesh()
    V2, F2 = np.asarray(mesh.vertex_matrix(), np.float64), np.asarray(mesh.face_matrix(), np.int64)
    distance, kept = cKDTree(work.V).query(V2)
    if len(F2) == 0 or distance.max() > 1e-9 * diag or len(np.unique(kept)) != len(V2):
        raise InputMeshError(path, f"decimation to {target_faces} faces gave a mesh whose vertices are not the "
                             "input's", "decimate the mesh yourself (pymeshlab, MeshLab) and give nssm the result, or "
                             "set intake.decimate_to: 0")
    old_faces = {tuple(sorted(f)): k for k, f in enumerate(work.F.tolist())}
    same_face = np.array([old_faces.get(tuple(sorted(f)), -1) for f in kept[F2].tolist()], np.int64)
    work.face_origin = np.where(same_face >= 0, work.face_origin[np.maximum(same_face, 0)], -1)
    _, nearest = cKDTree(V2).query(work.V)
    valid = work.vertex_from_input >= 0
    work.vertex_from_input[valid] = nearest[work.vertex_from_input[valid]]
    work.vertex_origin = work.vertex_origin[kept]
    work.V, work.F = V2, F2
    work.record("decimate", n_before - len(F2),
                f"decimated {n_before} -> {len(F2)} faces (quadric edge collapse, intake.decimate_to {target_faces}); "
                "an input vertex it removed stands for its nearest kept vertex")


def _consistent_orientation(work: _Work, path, fix: bool) -> None:
    conflicts = topology.inconsistent_orientation_edges(work.F)
    if conflicts:
        if not fix:
            raise InputMeshError(
                path,
                f"face orientation is inconsistent ({conflicts} directed edges are used twice)",
                "set intake.fix_orientation: true, or re-orient the faces (MeshLab: Re-Orient all faces coherently)",
            )
        import trimesh

        mesh = trimesh.Trimesh(work.V, work.F, process=False)
        trimesh.repair.fix_winding(mesh)
        F2 = np.asarray(mesh.faces, dtype=np.int64)
        flipped = int((~np.all(F2 == work.F, axis=1)).sum())
        work.F = F2
        if topology.inconsistent_orientation_edges(work.F):
            raise InputMeshError(path, "face orientation could not be made consistent (non-orientable?)", "check the mesh")
        work.record("fix_orientation", flipped, f"re-oriented {flipped} faces to make the orientation consistent")


def _outward(work: _Work, path, fix: bool) -> None:
    volume = topology.signed_volume(work.V, work.F)
    if volume < 0:
        if not fix:
            raise InputMeshError(path, "faces are oriented inwards (negative volume)", "set intake.fix_orientation: true")
        work.F = work.F[:, [0, 2, 1]]
        work.record("flip_inward", len(work.F), "flipped all faces so normals point outwards")


