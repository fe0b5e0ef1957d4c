"""Intake: every defect refused with its message, every repair recorded, normalisation exact."""

import json

import numpy as np
import pytest

from nssm import topology
from nssm.artifact import read_artifact
from nssm.config import section_defaults
from nssm.errors import InputMeshError
from nssm.intake import intake_mesh, run_intake
from nssm.meshio import write_off

from conftest import cube, icosphere, torus

PARAMS = section_defaults("intake")


def intake(V, F, **overrides):
    return intake_mesh(V, F, "mesh.off", {**PARAMS, **overrides})


def test_clean_sphere_is_normalised_exactly():
    V, F = icosphere(2, radius=3.0)
    V = V + [5.0, -2.0, 1.0]
    r = intake(V, F)
    assert r.repairs == []
    extent = r.vertices.max(0) - r.vertices.min(0)
    assert extent.max() == pytest.approx(1.0)
    assert np.allclose(0.5 * (r.vertices.max(0) + r.vertices.min(0)), 0.0)
    assert r.C == pytest.approx(np.sqrt(4.0 / topology.surface_area(r.vertices, r.faces)))
    homogeneous = np.c_[V, np.ones(len(V))]
    assert np.allclose((homogeneous @ r.transform.T)[:, :3], r.vertices)
    back = np.c_[r.vertices, np.ones(len(V))] @ np.linalg.inv(r.transform).T
    assert np.allclose(back[:, :3], V)


def test_up_axis_rotates_onto_y():
    V, F = icosphere(1)
    V = V * [1.0, 1.0, 3.0]  # long along z
    r = intake(V, F, up_axis="+Z")
    extent = r.vertices.max(0) - r.vertices.min(0)
    assert np.argmax(extent) == 1


def test_genus_one_is_refused_with_genus():
    V, F = torus()
    with pytest.raises(InputMeshError, match="genus 1"):
        intake(V, F)


def test_shrec07_chairs_102_and_105_are_refused_with_genus_3(shared_data):
    from nssm.meshio import read_mesh

    for name in ("102", "105"):
        path = shared_data / "shrec07" / "Meshes" / f"{name}.off"
        V, F = read_mesh(path)
        with pytest.raises(InputMeshError, match="genus 3") as info:
            intake_mesh(V, F, path, PARAMS)
        assert str(path) in str(info.value)


def test_nan_coordinates_are_refused():
    V, F = icosphere(1)
    V[3] = np.nan
    with pytest.raises(InputMeshError, match="NaN or infinite coordinates.*vertex 3"):
        intake(V, F)


def test_unused_nan_vertex_is_removed_and_recorded():
    V, F = icosphere(1)
    V = np.vstack([V, [np.nan, 0, 0]])
    r = intake(V, F)
    assert [x["repair"] for x in r.repairs] == ["remove_vertices"]
    assert r.vertex_from_input[-1] == -1 and len(r.vertices) == len(V) - 1


def test_two_components_refused_then_largest_kept():
    V1, F1 = icosphere(2)
    V2, F2 = icosphere(0, radius=0.1)
    V = np.vstack([V1, V2 + 5.0])
    F = np.vstack([F1, F2 + len(V1)])
    with pytest.raises(InputMeshError, match="2 connected components.*keep_largest_component"):
        intake(V, F)
    r = intake(V, F, keep_largest_component=True)
    assert "keep_largest_component" in [x["repair"] for x in r.repairs]
    assert len(r.faces) == len(F1) and np.all(r.vertex_from_input[len(V1):] == -1)
    assert np.array_equal(r.input_face_index, np.arange(len(F1)))


def test_non_manifold_edge_is_refused():
    V, F = icosphere(1)
    a, b = F[0][:2]
    V = np.vstack([V, [5.0, 5.0, 5.0]])
    F = np.vstack([F, [a, b, len(V) - 1]])  # a third face on edge a-b
    with pytest.raises(InputMeshError, match="not edge-manifold: 1 edges"):
        intake(V, F)


def test_non_manifold_vertex_is_refused():
    # Two spheres touching at one shared vertex: edge-manifold, connected, but pinched there.
    V1, F1 = icosphere(1)
    V2 = 2 * V1[0] - V1  # point reflection through vertex 0: the copy lies outside, touching at V1[0]
    remap = np.concatenate([[0], len(V1) + np.arange(len(V1) - 1)])
    V = np.vstack([V1, V2[1:]])
    F = np.vstack([F1, remap[F1][:, [0, 2, 1]]])
    with pytest.raises(InputMeshError, match="1 non-manifold vertices \\(first: 0\\)"):
        intake(V, F)


def test_holes_refused_by_default_and_closed_when_allowed():
    V, F = icosphere(2)
    # open a hole: drop the faces around vertex 0 (a 5-edge boundary loop)
    F_open = F[~(F == 0).any(1)]
    with pytest.raises(InputMeshError, match="open: 1 holes with \\[5\\] boundary edges.*close_holes_max_edges >= 5"):
        intake(V, F_open)
    with pytest.raises(InputMeshError, match="exceeds intake.close_holes_max_edges = 4"):
        intake(V, F_open, close_holes_max_edges=4)
    r = intake(V, F_open, close_holes_max_edges=8)
    closing = [x for x in r.repairs if x["repair"] == "close_holes"]
    assert closing and closing[0]["count"] == 1
    assert r.report["genus"] == 0 and r.report["n_boundary_edges"] == 0
    assert (r.input_face_index == -1).sum() == len(r.faces) - len(F_open)


def test_duplicate_vertices_are_merged_and_mapped():
    V, F = cube()
    # split vertex 0: a copy used by two of its faces
    V2 = np.vstack([V, V[0]])
    F2 = F.copy()
    uses = np.flatnonzero((F2 == 0).any(1))[:2]
    F2[uses] = np.where(F2[uses] == 0, 8, F2[uses])
    r = intake(V2, F2)
    merge = [x for x in r.repairs if x["repair"] == "merge_vertices"]
    assert merge and merge[0]["count"] == 1
    assert len(r.vertices) == 8 and r.vertex_from_input[8] == r.vertex_from_input[0]


def test_degenerate_and_duplicate_faces_are_dropped():
    V, F = icosphere(1)
    F2 = np.vstack([F, F[5], [1, 1, 2]])
    r = intake(V, F2)
    kinds = {x["repair"]: x["count"] for x in r.repairs}
    assert kinds == {"drop_degenerate_faces": 1, "drop_duplicate_faces": 1}
    assert len(r.faces) == len(F) and np.array_equal(r.input_face_index, np.arange(len(F)))


def test_inconsistent_and_inward_orientation_are_fixed():
    V, F = icosphere(2)
    F_bad = F.copy()
    F_bad[:7] = F_bad[:7, [0, 2, 1]]
    r = intake(V, F_bad)
    assert "fix_orientation" in [x["repair"] for x in r.repairs]
    assert topology.inconsistent_orientation_edges(r.faces) == 0 and topology.signed_volume(r.vertices, r.faces) > 0
    r = intake(V, F[:, [0, 2, 1]])
    assert [x["repair"] for x in r.repairs] == ["flip_inward"]
    with pytest.raises(InputMeshError, match="orientation is inconsistent"):
        intake(V, F_bad, fix_orientation=False)


def test_artifact_records_repairs(tmp_path):
    V, F = icosphere(1)
    path = tmp_path / "m.off"
    write_off(path, V, np.vstack([F, F[0]]))
    run_intake(path, tmp_path / "intake.h5", PARAMS, "abc")
    art = read_artifact(tmp_path / "intake.h5", "intake")
    repairs = json.loads(art.attrs["repairs_json"])
    assert repairs == [{"repair": "drop_duplicate_faces", "count": 1, "detail": "dropped 1 duplicate faces"}]
    assert art.attrs["code_fingerprint"] == "abc" and art.params == PARAMS
    assert art.attrs["C"] == pytest.approx(np.sqrt(4 / art.attrs["area"]))


def test_coincident_vertices_of_a_closed_manifold_are_left_alone(shared_data):
    """FAUST remeshes hold distinct vertices at identical positions; merging them would create
    non-manifold edges (it made intake refuse 8 of the 50 shapes), so a closed mesh keeps them."""
    from nssm.meshio import read_mesh

    path = shared_data / "faust_r" / "vtx_5k" / "tr_reg_003.off"
    V, F = read_mesh(path)
    assert len(np.unique(V, axis=0)) < len(V)  # the file really has coincident vertices
    r = intake_mesh(V, F, path, PARAMS)
    assert r.repairs == [] and len(r.vertices) == len(V)
