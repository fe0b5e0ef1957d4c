"""The final map exported in the input files' own numbering (nssm/maps/export.py, stages/export-map.py)."""

import subprocess
import sys

import numpy as np
import pytest

from nssm.errors import DatasetError
from nssm.maps.export import EXPORT_FILES, IntakeIndex, InputMap, to_input_numbering, write_export

from conftest import REPO, icosphere

# Target B's input file: a tetrahedron on v0..v3, v4 unused, v5 a copy of v2 that face 3 uses.
V_B = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [5, 5, 5], [0, 1, 0]], dtype=np.float64)
F_B = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 5]])
# Its intake: v4 removed, v5 merged into v2, vertices renumbered (intake 0..3 = input 3, 0, 1, 2), faces
# reordered, rotated and turned round, and a face hole filling added (input face -1).
B = IntakeIndex(
    faces=np.array([[3, 0, 2],  # input face 3 (1, 3, 5) turned round
                    [2, 3, 1],  # input face 0 (0, 1, 2) rotated
                    [1, 3, 0],  # input face 1 (0, 2, 3)
                    [1, 0, 2],  # input face 2 (0, 3, 1)
                    [0, 1, 2]]),  # added by hole filling
    input_vertex_index=np.array([3, 0, 1, 2]),
    input_face_index=np.array([3, 0, 1, 2, -1]),
    vertex_from_input=np.array([1, 2, 3, 0, -1, 3]),
)
# Source A: 4 input vertices, intake removed input vertex 1 and numbers input 2, 3, 0 as 0, 1, 2.
A = IntakeIndex(faces=np.zeros((1, 3), dtype=np.int64), input_vertex_index=np.array([2, 3, 0]),
                input_face_index=np.array([0]), vertex_from_input=np.array([2, -1, 0, 1]))
# The map in intake numbering: a point per intake vertex of A on B's intake mesh.
MAP_FACE = np.array([0, 4, 2])
MAP_BARY = np.array([[0.2, 0.3, 0.5], [0.1, 0.7, 0.2], [0.6, 0.3, 0.1]])


def test_a_map_in_intake_numbering_is_given_in_the_input_files_numbering():
    m = to_input_numbering(MAP_FACE, MAP_BARY, A, B, V_B, F_B)
    assert (m.n_removed, m.n_snapped) == (1, 1)
    # input vertex 0 of A is intake vertex 2: intake face 2 = input face 1, corners in the same order
    assert m.face[0] == 1 and np.allclose(m.bary[0], [0.6, 0.3, 0.1]) and m.vertex[0] == 0
    # input vertex 1 was removed by intake
    assert m.face[1] == -1 and (m.bary[1] == -1).all() and m.vertex[1] == -1
    # input vertex 2 is intake vertex 0: intake face 0 is input face 3 turned round, whose corners
    # (1, 3, 5) are intake (2, 0, 3) -> the barycentrics (0.2, 0.3, 0.5) of intake corners (3, 0, 2) reverse
    assert m.face[2] == 3 and np.allclose(m.bary[2], [0.5, 0.3, 0.2]) and m.vertex[2] == 1
    # input vertex 3 is intake vertex 1, whose image lies on the face hole filling added: moved to that
    # face's largest corner, intake vertex 1 = input vertex 0, on an input face that has it
    assert 0 in F_B[m.face[3]] and m.vertex[3] == 0
    assert np.array_equal(m.bary[3], (F_B[m.face[3]] == 0).astype(float))


def test_the_exported_point_is_the_same_point_of_the_surface():
    V_intake = V_B[B.input_vertex_index]
    m = to_input_numbering(MAP_FACE, MAP_BARY, A, B, V_B, F_B)
    for row, intake_vertex in ((0, 2), (2, 0)):  # the rows not moved off an added face
        before = MAP_BARY[intake_vertex] @ V_intake[B.faces[MAP_FACE[intake_vertex]]]
        assert np.allclose(m.bary[row] @ V_B[F_B[m.face[row]]], before)


def test_a_map_of_another_pair_or_a_changed_file_is_refused():
    with pytest.raises(DatasetError, match="another pair"):
        to_input_numbering(MAP_FACE[:2], MAP_BARY[:2], A, B, V_B, F_B)
    with pytest.raises(DatasetError, match="another pair"):
        to_input_numbering(np.array([0, 4, 5]), MAP_BARY, A, B, V_B, F_B)
    with pytest.raises(DatasetError, match="changed since intake"):
        to_input_numbering(MAP_FACE, MAP_BARY, A, B, V_B[:5], F_B)
    with pytest.raises(DatasetError, match="does not describe this input file"):
        to_input_numbering(MAP_FACE, MAP_BARY, A, B, V_B, F_B[[0, 1, 2, 0]])


def _mesh_intake_changes():
    """An icosphere as a messy file: an unused vertex first, a seam of duplicated vertices, faces inward."""
    V, F = icosphere(2)
    k = 0
    around = np.flatnonzero((F == k).any(axis=1))
    F = F.copy()
    F[around[:2]] = np.where(F[around[:2]] == k, len(V), F[around[:2]])  # two faces use a copy of vertex k
    V = np.vstack([V, V[k]])
    V = np.vstack([[9.0, 9.0, 9.0], V])  # unused vertex 0: every other vertex shifts by one
    return V, F[:, ::-1] + 1


def test_an_identity_map_after_a_real_intake_maps_every_input_vertex_to_itself():
    from nssm.config import section_defaults
    from nssm.data.intake import intake_mesh

    V_in, F_in = _mesh_intake_changes()
    result = intake_mesh(V_in, F_in, "messy.off", section_defaults("intake"))
    kinds = {r["repair"] for r in result.repairs}
    assert {"remove_vertices", "merge_vertices", "flip_inward"} <= kinds, kinds
    index = IntakeIndex(result.faces, result.input_vertex_index, result.input_face_index, result.vertex_from_input)
    # identity in intake numbering: each vertex to a face that has it, all weight on it
    n = len(result.vertices)
    face = np.empty(n, dtype=np.int64)
    face[result.faces.ravel()] = np.repeat(np.arange(len(result.faces)), 3)
    bary = (result.faces[face] == np.arange(n)[:, None]).astype(float)
    m = to_input_numbering(face, bary, index, index, V_in, F_in)
    assert m.n_removed == 1 and m.face[0] == -1 and m.vertex[0] == -1
    kept = np.arange(1, len(V_in))
    assert np.allclose(np.einsum("rk,rkd->rd", m.bary[kept], V_in[F_in[m.face[kept]]]), V_in[kept])
    # the nearest vertex is the vertex itself (or its duplicate, at the same place)
    assert np.allclose(V_in[m.vertex[kept]], V_in[kept])
    assert (m.vertex[kept] == kept).sum() >= len(kept) - 2


def test_export_files_read_back(tmp_path):
    m = to_input_numbering(MAP_FACE, MAP_BARY, A, B, V_B, F_B)
    back = InputMap(np.array([2, 0]), np.array([[1.0, 0, 0], [0, 0.25, 0.75]]), np.array([3, 3]), 0, 0)
    paths = write_export(tmp_path / "export", m, back, "meshes/a.off", "meshes/b.ply")
    assert [p.name for p in paths] == list(EXPORT_FILES) and all(p.is_file() for p in paths)
    rows = np.loadtxt(tmp_path / "export" / "map_A_to_B.txt")
    assert rows.shape == (4, 4) and np.array_equal(rows[:, 0], m.face) and np.allclose(rows[:, 1:], m.bary)
    assert (rows[1] == -1).all()
    vts = np.loadtxt(tmp_path / "export" / "map_A_to_B.vts", dtype=int)
    assert vts.tolist() == [1, 0, 2, 1]  # 1-based, 0 where intake removed the vertex
    assert np.loadtxt(tmp_path / "export" / "map_B_to_A.vts", dtype=int).tolist() == [4, 4]
    npz = np.load(tmp_path / "export" / "map.npz")
    assert np.array_equal(npz["a_to_b_vertex"], m.vertex) and np.array_equal(npz["b_to_a_face"], [2, 0])
    assert str(npz["mesh_b"]) == "meshes/b.ply"
    readme = (tmp_path / "export" / "README.txt").read_text()
    assert "1-based" in readme and "meshes/a.off" in readme and "no header" in readme


def test_export_stage_runs_on_artifacts(tmp_path):
    from nssm.artifact import write_artifact
    from nssm.config import section_defaults
    from nssm.cli import Context
    from nssm.stages import intake as intake_stage

    def run_intake(mesh, out, params):
        return intake_stage.run({"mesh": mesh}, out, params, Context())
    from nssm.data.meshio import write_off

    V_in, F_in = _mesh_intake_changes()
    mesh = tmp_path / "messy.off"
    write_off(mesh, V_in, F_in)
    intake = run_intake(mesh, tmp_path / "intake.h5", section_defaults("intake"))
    n, faces = len(intake.vertices), intake.faces
    face = np.empty(n, dtype=np.int64)
    face[faces.ravel()] = np.repeat(np.arange(len(faces)), 3)
    bary = (faces[face] == np.arange(n)[:, None]).astype(float)
    write_artifact(tmp_path / "distill-map.h5", "distill-map", {
        "map_ab_face": face, "map_ab_bary": bary, "map_ba_face": face, "map_ba_bary": bary,
        **{f"loss_{k}": np.zeros(1) for k in ("matches", "fold", "cones", "seamless", "smooth", "total")},
        "remaining_matches": np.ones(1, dtype=bool), "mapped_uv_a": np.zeros((1, 2)),
        "h_weights": np.zeros(1, dtype=np.float32)}, params={})
    out = tmp_path / "export"
    args = [sys.executable, str(REPO / "stages" / "export-map.py"), "--intake-a", tmp_path / "intake.h5",
            "--intake-b", tmp_path / "intake.h5", "--map", tmp_path / "distill-map.h5", "--map-stage", "distill-map",
            "--mesh-a", mesh, "--mesh-b", mesh, "--out-dir", out]
    proc = subprocess.run(args, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    vts = np.loadtxt(out / "map_A_to_B.vts", dtype=int)
    assert len(vts) == len(V_in) and vts[0] == 0 and np.allclose(V_in[vts[1:] - 1], V_in[1:])
    # a mesh file changed since intake is refused, naming it
    write_off(mesh, V_in * 2, F_in)
    proc = subprocess.run(args, capture_output=True, text=True)
    assert proc.returncode == 2 and "changed since intake" in proc.stderr and str(mesh) in proc.stderr


def test_the_toy_ground_truth_comes_back_in_a_messy_files_numbering(tmp_path):
    """The toy's dense ground truth A -> B, with B given as a messier file (an unused vertex first, a seam of
    duplicated vertices, faces inward): put into intake numbering, then exported by the stage, it is the
    ground truth again in that file's numbering."""
    from nssm.artifact import write_artifact
    from nssm.config import section_defaults
    from nssm.data.groundtruth import toy_dense_gt
    from nssm.cli import Context
    from nssm.stages import intake as intake_stage

    def run_intake(mesh, out, params):
        return intake_stage.run({"mesh": mesh}, out, params, Context())
    from nssm.data.meshio import read_mesh, write_off

    toy = REPO / "data" / "toy"
    VA, FA = read_mesh(toy / "creature_A.off")
    VB, FB = read_mesh(toy / "creature_B.off")
    gt_face, gt_bary = toy_dense_gt(toy / "creature_A_to_creature_B.gt.txt", n_vertices=len(VA), n_faces=len(FB))
    # the messy B: vertex i is i + 1, vertex 0 unused; faces around vertex 7 use a copy at the end; corners reversed
    around = np.flatnonzero((FB == 7).any(axis=1))[:2]
    FB2 = FB.copy()
    FB2[around] = np.where(FB2[around] == 7, len(VB), FB2[around])
    VB_messy = np.vstack([[5.0, 5.0, 5.0], VB, VB[7]])
    FB_messy = FB2[:, ::-1] + 1
    truth_bary = gt_bary[:, ::-1]  # the same faces, corners reversed
    write_off(tmp_path / "A.off", VA, FA)
    write_off(tmp_path / "B.off", VB_messy, FB_messy)
    a = run_intake(tmp_path / "A.off", tmp_path / "intake_A.h5", section_defaults("intake"))
    b = run_intake(tmp_path / "B.off", tmp_path / "intake_B.h5", section_defaults("intake"))
    assert {"remove_vertices", "merge_vertices", "flip_inward"} <= {r["repair"] for r in b.repairs}
    # the ground truth in intake numbering (what a perfect map artifact holds)
    intake_face = np.full(len(FB_messy), -1)
    intake_face[b.input_face_index[b.input_face_index >= 0]] = np.flatnonzero(b.input_face_index >= 0)
    f = intake_face[gt_face]
    rep_in = b.input_vertex_index[b.vertex_from_input[FB_messy[gt_face]]]
    rep_intake = b.input_vertex_index[b.faces[f]]
    perm = np.argmax(rep_intake[:, :, None] == rep_in[:, None, :], axis=2)  # intake slot <- input slot
    rows = a.input_vertex_index
    map_face, map_bary = f[rows], np.take_along_axis(truth_bary, perm, axis=1)[rows]
    n_b = len(b.vertices)
    write_artifact(tmp_path / "refine-map.h5", "refine-map", {
        "map_ab_face": map_face, "map_ab_bary": map_bary,
        "map_ba_face": np.zeros(n_b, dtype=np.int64), "map_ba_bary": np.tile([1.0, 0, 0], (n_b, 1)),
        "zoomout_vertex_ab": np.zeros(len(rows), dtype=np.int64), "zoomout_vertex_ba": np.zeros(n_b, dtype=np.int64),
        "mapped_uv_a": np.zeros((1, 2)), "h_weights": np.zeros(1, dtype=np.float32),
        "cones_b": np.arange(3, dtype=np.int64)},
        params={}, attrs={"refined": True})
    out = tmp_path / "export"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "export-map.py"),
                           "--intake-a", tmp_path / "intake_A.h5", "--intake-b", tmp_path / "intake_B.h5",
                           "--map", tmp_path / "refine-map.h5", "--mesh-a", tmp_path / "A.off",
                           "--mesh-b", tmp_path / "B.off", "--out-dir", out], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    rows = np.loadtxt(out / "map_A_to_B.txt")
    assert np.array_equal(rows[:, 0], gt_face) and np.allclose(rows[:, 1:], truth_bary, atol=1e-8)
    m = np.load(out / "map.npz")
    assert np.array_equal(m["a_to_b_face"], gt_face) and np.allclose(m["a_to_b_bary"], truth_bary)
    # B -> A: input vertex 0 of B was removed by intake; the copy of vertex 7 maps like vertex 7
    assert np.loadtxt(out / "map_B_to_A.vts", dtype=int)[0] == 0
    assert (m["b_to_a_face"][0], m["b_to_a_vertex"][0]) == (-1, -1)
    assert m["b_to_a_face"][len(VB) + 1] == m["b_to_a_face"][8]


def test_a_map_onto_a_decimated_mesh_is_exported_onto_the_input_surface():
    """B is an ellipsoid of 5120 faces that intake decimated to 500; A is the same file, not decimated, so the
    true map A -> B in input numbering is the identity. The map in intake numbering takes each vertex of A to the
    nearest point of B's decimated mesh; exported, each image lies on B's input surface next to the same vertex."""
    import igl

    from nssm.config import section_defaults
    from nssm.data.intake import intake_mesh

    V, F = icosphere(4)
    V = V * [1.0, 0.6, 0.4]
    params = section_defaults("intake")
    a = intake_mesh(V, F, "a.off", params)
    b = intake_mesh(V, F, "b.off", {**params, "decimate_to": 500})
    index_a = IntakeIndex(a.faces, a.input_vertex_index, a.input_face_index, a.vertex_from_input)
    index_b = IntakeIndex(b.faces, b.input_vertex_index, b.input_face_index, b.vertex_from_input, decimated=True)
    in_b = V[a.input_vertex_index] @ b.transform[:3, :3].T + b.transform[:3, 3]  # A's vertices in B's frame
    _, face, closest = igl.point_mesh_squared_distance(in_b, b.vertices, b.faces)
    tri = b.vertices[b.faces[face]]
    bary = igl.barycentric_coordinates(closest, tri[:, 0].copy(), tri[:, 1].copy(), tri[:, 2].copy())
    m = to_input_numbering(face, bary, index_a, index_b, V, F)
    assert m.n_projected > 0.5 * len(V) and m.n_removed == 0 and m.n_snapped == 0
    point = np.einsum("rj,rjd->rd", m.bary, V[F[m.face]])
    assert np.allclose(m.bary.sum(axis=1), 1.0) and (m.bary >= 0).all()
    assert np.sqrt(igl.point_mesh_squared_distance(point, V, F)[0]).max() < 1e-9  # on the input surface
    error = np.linalg.norm(point - V, axis=1)
    assert error.max() < 0.05 and (m.vertex == np.arange(len(V))).mean() > 0.9


def test_the_intake_index_knows_a_decimated_mesh_from_its_repairs():
    import json

    class Artifact(dict):
        attrs = {}

    arrays = {k: np.zeros(3, np.int64) for k in ("input_vertex_index", "input_face_index", "vertex_from_input")}
    art = Artifact(faces=np.zeros((1, 3), np.int64), **arrays)
    art.attrs = {"repairs_json": json.dumps([{"repair": "decimate", "count": 10, "detail": ""}])}
    assert IntakeIndex.of(art).decimated
    art.attrs = {"repairs_json": json.dumps([{"repair": "merge_vertices", "count": 1, "detail": ""}])}
    assert not IntakeIndex.of(art).decimated
