"""Intake: every defect refused with its message, every repair recorded, normalisation exact."""

import json

import numpy as np
import pytest

from nssm.geometry import topology
from nssm.artifact import read_artifact
from nssm.config import section_defaults
from nssm.errors import InputMeshError
from nssm.cli import Context
from nssm.data.intake import intake_mesh
from nssm.stages import intake as intake_stage
from nssm.data.meshio import write_off

from conftest import REPO, cube, icosphere, torus

PARAMS = section_defaults("intake")


def run_intake(mesh, out, params, fingerprint=""):
    return intake_stage.run({"mesh": mesh}, out, params, Context(fingerprint=fingerprint))


def intake(V, F, reference=None, **overrides):
    return intake_mesh(V, F, "mesh.off", {**PARAMS, **overrides}, reference=reference)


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


def test_auto_up_axis_takes_the_longest_side_and_a_wrong_axis_warns():
    V, F = icosphere(1)
    V = V * [1.0, 0.8, 3.0]  # a "standing" shape, long along +z
    r = intake(V, F, up_axis="auto")
    assert r.up_axis == "+Z" and np.argmax(np.ptp(r.vertices, axis=0)) == 1
    assert not any("up axis" in w for w in r.warnings)
    r = intake(V, F, up_axis="+Y")  # the default, 0.27 of the longest side: lying on its side
    assert r.up_axis == "+Y" and any("configured up axis +Y spans 0.27" in w for w in r.warnings)
    assert not any("up axis" in w for w in intake(V, F, up_axis="+Z").warnings)


def test_bundled_datasets_stand_upright_after_intake(shared_data):
    """Each bundled dataset's configured up axis (config.yaml) puts a standing figure's height on +Y."""
    from nssm.config import stage_params, validate_config
    from nssm.data.datasets import adapter
    from nssm.data.meshio import read_mesh
    import yaml

    from conftest import REPO

    cfg = validate_config(yaml.safe_load((REPO / "config.yaml").read_text()))
    for name, shape in (("faust_r", "tr_reg_000"), ("tosca_noniso", "8_woman_01"), ("shrec19", "26"), ("shrec19", "1")):
        entry = cfg["datasets"][name]
        V, F = read_mesh(adapter(entry["adapter"]).mesh_path(shared_data / name, shape))
        params = stage_params(cfg, "intake", name)
        r = intake_mesh(V, F, shape, params)
        assert np.argmax(np.ptp(r.vertices, axis=0)) == 1, (name, shape)


def test_a_sphere_pinched_at_a_vertex_is_split_back_into_a_sphere():
    V, F = icosphere(2)
    i, j = 0, int(np.argmin(V @ V[0]))  # antipodal vertices: no face has both
    F = np.where(F == j, i, F)  # glue j onto i: two sheets now touch at vertex i
    r = intake(V, F)  # j is left unused and removed
    assert [x["repair"] for x in r.repairs] == ["unreferenced_vertices", "split_non_manifold_vertices"] or \
        "split_non_manifold_vertices" in [x["repair"] for x in r.repairs]
    assert r.report["genus"] == 0 and r.report["n_boundary_edges"] == 0 and len(r.vertices) == len(V)
    assert np.sum(r.input_vertex_index == i) == 2  # both copies come from the glued vertex
    with pytest.raises(InputMeshError, match="non-manifold vertices"):
        intake(V, F, split_non_manifold_vertices=False)


def test_genus_one_is_refused_with_genus():
    V, F = torus()
    with pytest.raises(InputMeshError, match="genus 1"):
        intake(V, F)


def test_shrec07_chairs_102_and_105_are_refused_with_genus_3(shared_data):
    from nssm.data.meshio import read_mesh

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


def test_non_manifold_vertex_is_refused_in_input_numbering():
    # Two spheres touching at one shared vertex: edge-manifold, connected, but pinched there.
    V1, F1 = icosphere(1)
    V2 = 2 * V1[0] - V1  # point reflection through vertex 0: the copy lies outside, touching at V1[0]
    remap = np.concatenate([[0], len(V1) + np.arange(len(V1) - 1)])
    V = np.vstack([V1, V2[1:]])
    F = np.vstack([F1, remap[F1][:, [0, 2, 1]]])
    with pytest.raises(InputMeshError, match="1 non-manifold vertices \\(first: input vertex 0\\)"):
        intake(V, F, split_non_manifold_vertices=False)
    # two unused vertices first: intake removes them, so its own numbering is the file's minus 2
    with pytest.raises(InputMeshError, match="1 non-manifold vertices \\(first: input vertex 2\\)"):
        intake(np.vstack([[[9.0, 9, 9], [8.0, 8, 8]], V]), F + 2, split_non_manifold_vertices=False)
    # split (the default), the two spheres come apart: two components, refused as such
    with pytest.raises(InputMeshError, match="component"):
        intake(V, F)


def test_non_manifold_edge_is_named_in_input_numbering():
    V, F = icosphere(1)
    a, b = F[0][:2]
    V = np.vstack([[9.0, 9, 9], V, [5.0, 5.0, 5.0]])  # an unused vertex first: removed, numbering shifts
    F = np.vstack([F + 1, [a + 1, b + 1, len(V) - 1]])
    with pytest.raises(InputMeshError, match=f"between input vertices {min(a, b) + 1} and {max(a, b) + 1}"):
        intake(V, F)


def sliver_sphere():
    """An icosphere with one near-zero-area sliver: face (a, b, x) split at c, a hair off the middle of
    edge a-b, and the sliver (a, b, c) closing the surface. Closed, consistently oriented, genus 0."""
    V, F = icosphere(2)
    a, b, x = F[0]
    c = len(V)
    V = np.vstack([V, 0.5 * (V[a] + V[b]) + 1e-15])
    F = np.vstack([F[1:], [[a, c, x], [c, b, x], [a, b, c]]])
    assert topology.mesh_report(V, F)["n_boundary_edges"] == 0
    assert 0 < topology.face_areas(V, F)[-1] <= PARAMS["degenerate_area_tolerance"] * 4  # diagonal ~2
    return V, F


def test_a_dropped_sliver_is_named_as_the_cause_of_its_hole_and_not_refilled():
    V, F = sliver_sphere()
    with pytest.raises(InputMeshError) as info:
        intake(V, F)
    message = str(info.value)
    assert "open: 1 holes with [3] boundary edges (1 of them left by the 1 degenerate" in message
    assert "close_holes_max_edges" not in message  # following that hint would only re-add the sliver
    assert "re-creates the degenerate face" in message and "meshing_remove_t_vertices" in message
    # filling the hole anyway is refused by the same tolerance (before: the sliver came back, accepted)
    with pytest.raises(InputMeshError, match="hole filling would add 1 degenerate faces.*left by the degenerate"):
        intake(V, F, close_holes_max_edges=3)
    # with a tolerance below the sliver's area it is a valid (thin) face: nothing dropped, nothing refused
    r = intake(V, F, degenerate_area_tolerance=1e-20)
    assert r.repairs == [] and len(r.faces) == len(F)


def test_a_hole_of_the_input_beside_a_dropped_sliver_keeps_the_close_holes_hint():
    V, F = sliver_sphere()
    far = int(np.argmin(V[:, 0]))  # a vertex far from the sliver (face 0 of the icosphere is elsewhere)
    ring = int((F == far).any(1).sum())  # removing its faces opens a hole of that many edges
    F = F[~(F == far).any(1)]
    with pytest.raises(InputMeshError) as info:
        intake(V, F)
    message = str(info.value)
    assert f"2 holes with [{ring}, 3] boundary edges (1 of them left by the 1 degenerate" in message
    assert f"close_holes_max_edges >= {ring}" in message and "for the holes of dropped degenerate faces" in message


def test_output_equal_to_the_input_mesh_is_refused(tmp_path):
    V, F = icosphere(1)
    path = tmp_path / "m.off"
    write_off(path, V, F)
    before = path.read_bytes()
    with pytest.raises(InputMeshError, match="the output path is the input mesh itself"):
        run_intake(path, path, PARAMS)
    (tmp_path / "link.off").symlink_to(path)
    with pytest.raises(InputMeshError, match="the output path is the input mesh itself"):
        run_intake(path, tmp_path / "link.off", PARAMS)
    with pytest.raises(InputMeshError, match="the output path is the input mesh itself"):
        run_intake(tmp_path / "sub" / ".." / "m.off", path, PARAMS)
    assert path.read_bytes() == before


def test_large_and_tiny_meshes_are_warned_about(caplog):
    import logging

    V, F = icosphere(1)
    with caplog.at_level(logging.WARNING, logger="nssm.data.intake"):
        r = intake(V, F)  # 80 faces
    assert len(r.warnings) == 1 and "only 80 faces" in r.warnings[0] and "only 80 faces" in caplog.text
    assert intake(*icosphere(2)).warnings == []  # 320 faces
    from nssm.data.intake import _size_warnings

    (text,) = _size_warnings("big.off", 300_000)
    # 30x a 10k-face shape: ~39 min of stage time and up to ~13.8 GB in a stage, and what to do
    assert "300000 faces" in text and " 39 min" in text and "13.8 GB" in text and "decimat" in text
    assert _size_warnings("ok.off", 200_000) == []


def test_stl_is_read_and_its_corners_merged_as_a_recorded_repair(tmp_path):
    import trimesh

    V, F = icosphere(2)
    path = tmp_path / "s.stl"
    path.write_bytes(trimesh.exchange.stl.export_stl(trimesh.Trimesh(V, F, process=False)))
    run_intake(path, tmp_path / "intake.h5", PARAMS)
    art = read_artifact(tmp_path / "intake.h5", "intake")
    repairs = json.loads(art.attrs["repairs_json"])
    assert [r["repair"] for r in repairs] == ["merge_vertices"] and repairs[0]["count"] == 3 * len(F) - len(V)
    assert len(art["vertices"]) == len(V) and len(art["faces"]) == len(F)
    # every corner of the file maps to its merged vertex; face i of the file is face i
    assert len(art["vertex_from_input"]) == 3 * len(F) and (art["vertex_from_input"] >= 0).all()
    assert np.array_equal(art["input_face_index"], np.arange(len(F)))
    assert topology.mesh_report(art["vertices"], art["faces"])["genus"] == 0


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
    from nssm.data.meshio import read_mesh

    path = shared_data / "faust_r" / "vtx_5k" / "tr_reg_003.off"
    V, F = read_mesh(path)
    assert len(np.unique(V, axis=0)) < len(V)  # the file really has coincident vertices
    r = intake_mesh(V, F, path, PARAMS)
    assert r.repairs == [] and len(r.vertices) == len(V)


def _binary_ply(path, V, faces, order="<", face_flags=False):
    """A binary PLY written by hand: float vertices, ``uchar int`` face lists (any sizes), optionally a
    ``uchar flags`` property after each face's list."""
    import struct

    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    head = (f"ply\nformat {fmt} 1.0\nelement vertex {len(V)}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
            + ("property uchar flags\n" if face_flags else "") + "end_header\n").encode()
    body = b"".join(struct.pack(order + "3f", *v) for v in V)
    body += b"".join(struct.pack(order + f"B{len(f)}i", len(f), *f) + (b"\x07" if face_flags else b"") for f in faces)
    path.write_bytes(head + body)
    return path


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("face_flags", [False, True])
def test_binary_ply_with_quads_is_refused_like_other_quad_inputs(tmp_path, order, face_flags):
    from nssm.data.meshio import read_mesh

    V, F = cube()
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    path = _binary_ply(tmp_path / "q.ply", V, quads, order, face_flags)
    with pytest.raises(InputMeshError, match="6 faces are not triangles \\(faces with 4 vertices\\) -- triangulate"):
        read_mesh(path)
    mixed = [tuple(f) for f in F[:4]] + quads[2:]  # triangles first, then quads: the row walk finds them
    with pytest.raises(InputMeshError, match="4 faces are not triangles \\(faces with 4 vertices\\)"):
        read_mesh(_binary_ply(tmp_path / "m.ply", V, mixed, order, face_flags))
    V2, F2 = read_mesh(_binary_ply(tmp_path / "t.ply", V, [tuple(f) for f in F], order, face_flags))
    assert np.array_equal(F2, F) and np.allclose(V2, V)


def test_ascii_ply_with_quads_is_refused_with_the_same_message(tmp_path):
    from nssm.data.meshio import read_mesh

    V, _ = cube()
    lines = ["ply", "format ascii 1.0", "element vertex 8", "property float x", "property float y", "property float z",
             "element face 2", "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(map(str, v)) for v in V] + ["4 0 1 3 2", "3 4 6 7"]
    (tmp_path / "q.ply").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputMeshError, match="1 faces are not triangles \\(faces with 4 vertices\\)"):
        read_mesh(tmp_path / "q.ply")


def test_binary_content_is_never_echoed_in_an_error(tmp_path):
    from nssm.data.meshio import read_mesh

    noise = bytes(range(256)) * 8
    for name in ("x.off", "x.ply", "x.stl", "x.obj", "x.mat"):
        (tmp_path / name).write_bytes(noise)
        with pytest.raises(InputMeshError) as info:
            read_mesh(tmp_path / name)
        message = str(info.value)
        assert message.startswith(str(tmp_path / name)) and message.isprintable() and "\\x" not in message, message
    (tmp_path / "y.off").write_bytes(b"\x00\x01OFF garbage\n")
    with pytest.raises(InputMeshError, match="first line is binary data, not text"):
        read_mesh(tmp_path / "y.off")
    (tmp_path / "z.off").write_text("PLY\n")
    with pytest.raises(InputMeshError, match="first line is 'PLY'"):  # text is still quoted
        read_mesh(tmp_path / "z.off")


def _toy(name):
    from nssm.data.meshio import read_mesh

    return read_mesh(REPO / "data" / "toy" / f"{name}.off")


@pytest.mark.parametrize("up, yaw_deg", [("-Z", 0.0), ("+X", 70.0), ("-Y", 200.0)])
def test_match_finds_the_axis_a_turned_copy_stands_on(up, yaw_deg):
    """The other toy creature, laid on an axis and turned about its height: match stands it up like the reference
    (auto would take its longest side, and the creature is not longest along its height)."""
    from nssm.data.intake import _UP_AXES
    from nssm.geometry.rotations import rot_y

    reference = intake(*_toy("creature_A"))
    V, F = _toy("creature_B")
    lying = V @ rot_y(yaw_deg).T @ _UP_AXES[up]  # the inverse of intake's rotation of `up` onto +Y, after a yaw
    r = intake(lying, F, up_axis="match", reference=(reference.vertices, reference.faces))
    assert r.up_axis == up and r.up_axis_rule == "match"
    assert set(r.up_axis_scores) == set(_UP_AXES) and r.up_axis_scores[up] == max(r.up_axis_scores.values())


def test_match_without_a_reference_is_auto():
    V, F = icosphere(1)
    r = intake(V * [1.0, 0.8, 3.0], F, up_axis="match")
    assert (r.up_axis, r.up_axis_rule, r.up_axis_scores) == ("+Z", "auto", {})


def test_orientation_references_walk_each_group_of_the_pair_list_from_its_first_shape():
    from nssm.data.datasets import orientation_references

    pairs = [("a", "b"), ("c", "d"), ("b", "c"), ("e", "a"), ("x", "y")]
    # a is first: b and e are its neighbours; c is reached through b, d through c; x starts its own group
    assert orientation_references(pairs) == {"b": "a", "e": "a", "c": "b", "d": "c", "y": "x"}
    assert orientation_references([("a", "b")] * 3 + [("b", "a")]) == {"b": "a"}


def test_match_is_recorded_in_the_intake_artifact(tmp_path):
    """Both creatures stand alike in their files; the first, longest along x, is laid on x by auto (the group's
    first shape), and match lays the second on x too, rather than on its own longest side."""
    ref_mesh, mesh = tmp_path / "a.off", tmp_path / "b.off"
    write_off(ref_mesh, *_toy("creature_A"))
    V, F = _toy("creature_B")
    write_off(mesh, V * [0.5, 1.0, 1.0], F)  # now longest along y
    params = {**PARAMS, "up_axis": "match"}
    intake_stage.run({"mesh": ref_mesh}, tmp_path / "a.h5", params, Context())
    intake_stage.run({"mesh": mesh, "reference": tmp_path / "a.h5"}, tmp_path / "b.h5", params, Context())
    art = read_artifact(tmp_path / "b.h5", "intake")
    assert (art.attrs["up_axis"], art.attrs["up_axis_rule"]) == ("+X", "match")
    assert art.attrs["up_axis_reference"] == str(tmp_path / "a.h5")
    assert max(json.loads(art.attrs["up_axis_scores_json"]).items(), key=lambda kv: kv[1])[0] == "+X"
    first = read_artifact(tmp_path / "a.h5", "intake").attrs
    assert (first["up_axis"], first["up_axis_rule"], first["up_axis_reference"]) == ("+X", "auto", "")


def test_decimation_keeps_input_vertices_and_the_input_numbering():
    """An ellipsoid of 20480 faces decimated to 2000: still closed and genus 0, every kept vertex an input vertex
    where the input has it (the transform takes one onto the other), every input vertex standing for a kept
    vertex near it, recorded as a repair; a mesh already small enough is left alone."""
    V, F = icosphere(5)
    V = V * [1.0, 0.6, 0.4]
    r = intake(V, F, decimate_to=2000)
    assert len(r.faces) <= 2000 and len(r.faces) >= 1900
    assert r.report["genus"] == 0 and r.report["n_boundary_edges"] == 0
    assert [x["repair"] for x in r.repairs] == ["decimate"] and r.repairs[0]["count"] == len(F) - len(r.faces)
    kept = r.input_vertex_index
    assert (kept >= 0).all() and len(np.unique(kept)) == len(r.vertices)
    to_intake = V @ r.transform[:3, :3].T + r.transform[:3, 3]
    assert np.allclose(to_intake[kept], r.vertices, atol=1e-12)
    assert np.array_equal(r.vertex_from_input[kept], np.arange(len(r.vertices)))  # a kept vertex stands for itself
    stand_in = r.vertices[r.vertex_from_input]
    assert np.linalg.norm(stand_in - to_intake, axis=1).max() < 0.1  # the decimated edges are ~0.05 long
    assert (r.input_face_index >= -1).all() and (r.input_face_index < len(F)).all()
    same = r.input_face_index >= 0
    assert np.array_equal(np.sort(kept[r.faces[same]], axis=1), np.sort(F[r.input_face_index[same]], axis=1))
    assert intake(*icosphere(2), decimate_to=2000).repairs == []  # 320 faces


@pytest.mark.parametrize("axis", [(-1.0, 0.0, 0.0), (0.3, -0.2, 0.93), (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)])
def test_the_least_rotation_takes_the_axis_onto_up(axis):
    from nssm.data.intake import rotation_onto_y

    a = np.asarray(axis) / np.linalg.norm(axis)
    R = rotation_onto_y(a)
    assert np.allclose(R @ a, [0, 1, 0]) and np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1)
    perpendicular = np.cross(a, [0, 1, 0])
    if np.linalg.norm(perpendicular) > 1e-9:  # the least rotation turns about the axis perpendicular to both
        assert np.allclose(R @ perpendicular, perpendicular)


def test_a_shape_stood_up_is_normalised_again_and_its_transform_composed():
    """A capsule-like ellipsoid lying along x (the body's axis -x: head at -x) stands along +y afterwards, head
    up, longest side 1 and centred; transform still takes the input onto the result, numbering kept."""
    from nssm.data.intake import stand_upright

    V, F = icosphere(2)
    V = V * [3.0, 0.5, 0.8] + [2.0, 1.0, -1.0]
    head = int(np.argmin(V[:, 0]))
    r = intake(V, F)
    s = stand_upright(r, np.array([-1.0, 0.0, 0.0]))
    extent = np.ptp(s.vertices, axis=0)
    assert np.argmax(extent) == 1 and extent.max() == pytest.approx(1.0)
    assert np.allclose(0.5 * (s.vertices.max(0) + s.vertices.min(0)), 0.0)
    assert s.vertices[head, 1] == pytest.approx(s.vertices[:, 1].max())
    assert np.allclose((np.c_[V, np.ones(len(V))] @ s.transform.T)[:, :3], s.vertices)
    assert s.area == pytest.approx(topology.surface_area(s.vertices, s.faces)) and s.stood_up and not r.stood_up
    assert np.array_equal(s.faces, r.faces) and np.array_equal(s.vertex_from_input, r.vertex_from_input)


def test_upright_off_leaves_a_shape_and_records_so(tmp_path):
    mesh = tmp_path / "lying.off"
    V, F = icosphere(2)
    write_off(mesh, V * [3.0, 0.5, 0.8], F)
    run_intake(mesh, tmp_path / "off.h5", {**PARAMS, "upright": "off"})
    art = read_artifact(tmp_path / "off.h5", "intake")
    assert art.attrs["upright_rule"] == "off" and not art.attrs["upright_turned"]
    assert json.loads(art.attrs["upright_axis_json"]) is None
