"""The final map exported in the input files' own numbering (the `maps` target, stages/export-map.py).

Every stage works on intake's repaired mesh (its own vertex and face numbering); a user has the files
they gave. For every vertex of A's input file this gives the face of B's input file its image lies
in, with barycentric coordinates in that face's own corner order, and the nearest of that face's
corners as a plain vertex map (like the datasets' ``.vts`` files and BIM's maps); B -> A likewise.

Intake's index arrays translate between the numberings: ``vertex_from_input`` (input vertex -> intake
vertex, -1 if intake removed it; merged duplicates point to the kept copy), ``input_face_index``
(intake face -> input face, -1 for a face hole filling added) and ``input_vertex_index`` (intake
vertex -> input vertex). Intake may also have turned faces round (orientation repairs), which
permutes their corners: corners are matched through ``input_vertex_index``, so barycentrics follow
the input file's corner order. An image on a face hole filling added (no face of the input file) is
moved to that face's corner with the largest barycentric coordinate, a vertex of the input file, and
counted (``n_snapped``). On a mesh intake decimated (``intake.decimate_to``) an image on a face the
collapse made is projected onto the input file's surface (``n_projected``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nssm.errors import DatasetError
from nssm.geometry.triangles import barycentric_interpolate

log = logging.getLogger(__name__)

# The files of an export folder (results/<dataset>/pairs/<src>/<tgt>/export/).
EXPORT_FILES = ("map_A_to_B.txt", "map_B_to_A.txt", "map_A_to_B.vts", "map_B_to_A.vts", "map.npz", "README.txt")


@dataclass(frozen=True)
class IntakeIndex:
    """What an intake artifact says about one mesh's numbering (the datasets of the same names)."""

    faces: np.ndarray  # (m, 3) intake faces, intake vertex ids
    input_vertex_index: np.ndarray  # (n,) intake vertex -> input vertex (-1: added by a repair)
    input_face_index: np.ndarray  # (m,) intake face -> input face (-1: added by hole filling)
    vertex_from_input: np.ndarray  # (n_input,) input vertex -> intake vertex (-1: removed)

    decimated: bool = False  # intake.decimate_to collapsed edges: most faces are not the input file's

    @classmethod
    def of(cls, artifact) -> "IntakeIndex":
        import json

        repairs = json.loads(artifact.attrs.get("repairs_json", "[]"))
        return cls(*(np.asarray(artifact[k], dtype=np.int64) for k in
                     ("faces", "input_vertex_index", "input_face_index", "vertex_from_input")),
                   decimated=any(r["repair"] == "decimate" for r in repairs))


@dataclass(frozen=True)
class InputMap:
    """A map from one input file's vertices onto the other input file's surface."""

    face: np.ndarray  # (n_input,) int64 face of the other input file, -1 where intake removed the vertex
    bary: np.ndarray  # (n_input, 3) float64 barycentrics in that face's corner order, -1 rows likewise
    vertex: np.ndarray  # (n_input,) int64 nearest corner of that face (0-based), -1 likewise
    n_removed: int  # vertices of the input file intake removed (their rows are -1)
    n_snapped: int  # images on faces hole filling added, moved to that face's nearest corner
    n_projected: int = 0  # images on faces decimation made, projected onto the input file's surface


def to_input_numbering(face, bary, src: IntakeIndex, tgt: IntakeIndex, tgt_input_vertices, tgt_input_faces) -> InputMap:
    """A map in intake numbering (for each intake vertex of the source, a face of the target's intake
    mesh and barycentrics) -> the same map for each vertex of the source's input file, on the target's
    input file (``tgt_input_vertices`` (k, 3) and ``tgt_input_faces`` (l, 3), as the file reads)."""
    face = np.asarray(face, dtype=np.int64)
    bary = np.asarray(bary, dtype=np.float64)
    V_in = np.asarray(tgt_input_vertices, dtype=np.float64)
    F_in = np.asarray(tgt_input_faces, dtype=np.int64)
    n_src = len(src.input_vertex_index)
    if face.shape != (n_src,) or bary.shape != (n_src, 3):
        raise DatasetError(f"the map has {len(face)} rows but the source's intake mesh has {n_src} vertices: "
                           "it belongs to another pair")
    if len(face) and (face.min() < 0 or face.max() >= len(tgt.faces)):
        raise DatasetError(f"the map's face ids span {face.min()}..{face.max()} but the target's intake mesh has "
                           f"{len(tgt.faces)} faces: it belongs to another pair")
    too_few_faces = len(tgt.input_face_index) and tgt.input_face_index.max() >= len(F_in)
    if len(V_in) != len(tgt.vertex_from_input) or too_few_faces:
        raise DatasetError(f"the target's input file has {len(V_in)} vertices and {len(F_in)} faces, but its intake "
                           f"artifact was made from {len(tgt.vertex_from_input)} vertices and face ids up to "
                           f"{tgt.input_face_index.max()}: the file changed since intake -- rerun intake")

    face, bary = face.copy(), bary.copy()
    added = tgt.input_face_index[face] < 0
    # decimation: an image on a face the collapse made lies near, not on, the input surface; projected onto it
    project = added.copy() if tgt.decimated else np.zeros_like(added)
    added &= ~project
    n_snapped = int(added.sum())
    if n_snapped:
        home_face, home_slot = _input_face_at_vertex(tgt)
        corner = tgt.faces[face[added], np.argmax(bary[added], axis=1)]
        if (home_face[corner] < 0).any():
            raise DatasetError("a vertex of a face hole filling added lies on no face of the input file")
        face[added] = home_face[corner]
        bary[added] = np.eye(3)[home_slot[corner]]

    on_input = ~project
    face_out = np.full(len(face), -1, dtype=np.int64)
    bary_in = np.zeros((len(face), 3))
    # intake corner order -> the input file's: match corners by their input vertex (merged copies and
    # split copies share it)
    corners_in = F_in[tgt.input_face_index[face[on_input]]]  # (k, 3) input vertex ids
    intake_of_corner = tgt.vertex_from_input[corners_in]
    if (intake_of_corner < 0).any():
        raise DatasetError("a corner of a face intake kept was removed by intake: the intake artifact does not "
                           "describe this input file -- rerun intake")
    rep_in = tgt.input_vertex_index[intake_of_corner]
    rep_intake = tgt.input_vertex_index[tgt.faces[face[on_input]]]
    match = rep_in[:, :, None] == rep_intake[:, None, :]  # [row, input slot, intake slot]
    if not (match.sum(axis=2) == 1).all():
        raise DatasetError("faces of the input file do not match the intake mesh's: the intake artifact does not "
                           "describe this input file -- rerun intake")
    face_out[on_input] = tgt.input_face_index[face[on_input]]
    bary_in[on_input] = np.take_along_axis(bary[on_input], match.argmax(axis=2), axis=1)
    if project.any():
        face_out[project], bary_in[project] = _project_onto_input(face[project], bary[project], tgt, V_in, F_in)
    corners = F_in[face_out]
    point = barycentric_interpolate(V_in, corners, np.arange(len(face_out)), bary_in)
    nearest = np.argmin(np.linalg.norm(V_in[corners] - point[:, None, :], axis=2), axis=1)
    vertex = corners[np.arange(len(face_out)), nearest]

    rows = src.vertex_from_input
    kept = rows >= 0
    out_face = np.full(len(rows), -1, dtype=np.int64)
    out_bary = np.full((len(rows), 3), -1.0)
    out_vertex = np.full(len(rows), -1, dtype=np.int64)
    out_face[kept] = face_out[rows[kept]]
    out_bary[kept] = bary_in[rows[kept]]
    out_vertex[kept] = vertex[rows[kept]]
    return InputMap(out_face, out_bary, out_vertex, n_removed=int((~kept).sum()), n_snapped=n_snapped,
                    n_projected=int(project.sum()))


def _project_onto_input(face, bary, tgt: IntakeIndex, V_in, F_in) -> tuple[np.ndarray, np.ndarray]:
    """Images on a decimated intake mesh -> the nearest point of the input file's surface: ``(input face,
    barycentrics in its corner order)``. A decimated mesh's vertices are input vertices, so its images are
    placed in the input file's coordinates exactly before the projection."""
    import igl

    corners = tgt.input_vertex_index[tgt.faces[face]]
    if (corners < 0).any():
        raise DatasetError("a vertex of the decimated intake mesh is not one of the input file's -- rerun intake")
    points = np.einsum("rj,rjd->rd", bary, V_in[corners])
    _, nearest_face, closest = igl.point_mesh_squared_distance(points, V_in, F_in)
    nearest_face = np.asarray(nearest_face, dtype=np.int64)
    tri = V_in[F_in[nearest_face]]
    out = np.asarray(igl.barycentric_coordinates(closest, tri[:, 0].copy(), tri[:, 1].copy(), tri[:, 2].copy()),
                     dtype=np.float64).reshape(-1, 3)
    out = np.clip(out, 0.0, 1.0)
    return nearest_face, out / out.sum(axis=1, keepdims=True)


def _input_face_at_vertex(tgt: IntakeIndex) -> tuple[np.ndarray, np.ndarray]:
    """For each intake vertex, a face of the input file that has it (an intake face, -1 if none) and its slot."""
    home_face = np.full(len(tgt.input_vertex_index), -1, dtype=np.int64)
    kept = np.flatnonzero(tgt.input_face_index >= 0)
    for slot in range(3):
        home_face[tgt.faces[kept, slot]] = kept
    home_slot = np.zeros(len(home_face), dtype=np.int64)
    has = np.flatnonzero(home_face >= 0)
    home_slot[has] = np.argmax(tgt.faces[home_face[has]] == has[:, None], axis=1)
    return home_face, home_slot


def write_export(out_dir, ab: InputMap, ba: InputMap, mesh_a, mesh_b, map_path="") -> list[Path]:
    """The export folder: ``map_A_to_B.txt`` / ``map_B_to_A.txt`` (``face b0 b1 b2`` per input vertex),
    ``map_A_to_B.vts`` / ``map_B_to_A.vts`` (nearest vertex, 1-based), ``map.npz`` (the same arrays,
    0-based) and ``README.txt``. Returns the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, m in (("A_to_B", ab), ("B_to_A", ba)):
        np.savetxt(out / f"map_{name}.txt", np.column_stack([m.face, m.bary]), fmt=["%d", "%.9g", "%.9g", "%.9g"])
        np.savetxt(out / f"map_{name}.vts", np.where(m.vertex >= 0, m.vertex + 1, 0), fmt="%d")
    np.savez(out / "map.npz", a_to_b_face=ab.face, a_to_b_bary=ab.bary, a_to_b_vertex=ab.vertex,
             b_to_a_face=ba.face, b_to_a_bary=ba.bary, b_to_a_vertex=ba.vertex,
             mesh_a=np.array(str(mesh_a)), mesh_b=np.array(str(mesh_b)))
    (out / "README.txt").write_text(readme_text(ab, ba, mesh_a, mesh_b, map_path))
    return [out / name for name in EXPORT_FILES]


def readme_text(ab: InputMap, ba: InputMap, mesh_a, mesh_b, map_path="") -> str:
    lines = [
        "nssm map between two meshes, in the input files' own numbering (vertex i = the i-th vertex of the",
        "file, face j = its j-th face, both 0-based unless said otherwise).",
        f"A: {mesh_a} ({len(ab.face)} vertices)",
        f"B: {mesh_b} ({len(ba.face)} vertices)",
    ]
    if map_path:
        lines.append(f"map: {map_path}")
    lines += [
        "",
        "map_A_to_B.txt  one row per vertex of A: face b0 b1 b2 -- the face of B (0-based) its image lies in",
        "                and barycentric coordinates in that face's corner order (point = b0 V[F[face,0]] +",
        "                b1 V[F[face,1]] + b2 V[F[face,2]]); no header. map_B_to_A.txt: the same from B onto A.",
        "map_A_to_B.vts  one line per vertex of A: the vertex of B nearest its image (the nearest corner of",
        "                that face), 1-based like the datasets' .vts files; no header. map_B_to_A.vts likewise.",
        "map.npz         the same arrays for Python (numpy.load), 0-based: a_to_b_face, a_to_b_bary,",
        "                a_to_b_vertex, b_to_a_face, b_to_a_bary, b_to_a_vertex; mesh_a, mesh_b.",
        "",
        "Vertices intake removed (used by no face it kept, e.g. in a component it dropped) have no image: their rows",
        "are -1 -1 -1 -1 in the .txt, 0 in the .vts, -1 in map.npz.",
        f"A -> B: {ab.n_removed} such rows; B -> A: {ba.n_removed}.",
    ]
    if ab.n_snapped or ba.n_snapped:
        lines.append(f"Images on faces intake's hole filling added (not in the input file) were moved to that face's "
                     f"nearest corner: {ab.n_snapped} of A -> B, {ba.n_snapped} of B -> A.")
    if ab.n_projected or ba.n_projected:
        lines.append(f"A mesh was decimated at intake (intake.decimate_to): images on its decimated faces were projected "
                     f"onto the input file's surface ({ab.n_projected} of A -> B, {ba.n_projected} of B -> A), and "
                     "each input vertex the decimation removed maps as its nearest kept vertex does.")
    return "\n".join(lines) + "\n"


