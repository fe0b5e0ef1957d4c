"""Readers and topology checks against meshes with known answers."""

import numpy as np
import pytest
import scipy.io

from nssm.geometry import topology
from nssm.errors import InputMeshError
from nssm.data.meshio import read_mesh, write_off, write_ply

from conftest import cube, icosphere, torus


def test_cube_area_volume_and_genus():
    V, F = cube()
    assert topology.surface_area(V, F) == pytest.approx(6.0)
    assert topology.signed_volume(V, F) == pytest.approx(1.0)
    report = topology.mesh_report(V, F)
    assert report["genus"] == 0 and report["n_boundary_edges"] == 0 and report["euler_characteristic"] == 2


def test_sphere_is_genus_zero_and_torus_genus_one():
    V, F = icosphere(3)
    assert topology.mesh_report(V, F)["genus"] == 0
    assert topology.surface_area(V, F) == pytest.approx(4 * np.pi, rel=0.01)
    V, F = torus()
    report = topology.mesh_report(V, F)
    assert report["genus"] == 1 and report["euler_characteristic"] == 0


def test_non_manifold_vertex_of_a_bowtie():
    F = np.array([[0, 1, 2], [0, 3, 4]])
    assert topology.non_manifold_vertices(5, F).tolist() == [0]
    # a closed fan around vertex 0 is manifold
    assert len(topology.non_manifold_vertices(4, np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1]]))) == 0


def test_boundary_loops_of_an_open_cube():
    V, F = cube()
    loops = topology.boundary_loops(F[2:])  # remove one side (two triangles)
    assert len(loops) == 1 and len(loops[0]) == 4


@pytest.mark.parametrize("suffix", [".off", ".ply", ".obj"])
def test_round_trip_keeps_order(tmp_path, suffix):
    V, F = icosphere(1)
    path = tmp_path / f"s{suffix}"
    if suffix == ".off":
        write_off(path, V, F)
    elif suffix == ".ply":
        write_ply(path, V, F)
    else:
        lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in V] + [f"f {a + 1} {b + 1}/7 {c + 1}//3" for a, b, c in F]
        path.write_text("\n".join(lines) + "\n")
    V2, F2 = read_mesh(path)
    assert np.allclose(V2, V, atol=1e-8) and np.array_equal(F2, F)


def test_shrec19_mat_is_one_based(tmp_path):
    V, F = cube()
    path = tmp_path / "1.mat"
    shape = {"VERT": V, "TRIV": (F + 1).astype(np.uint16), "n": float(len(V)), "m": float(len(F))}
    scipy.io.savemat(path, {"Shape_df": shape})
    V2, F2 = read_mesh(path)
    assert np.array_equal(F2, F) and np.allclose(V2, V)


def test_real_shrec19_mat(shared_data):
    V, F = read_mesh(shared_data / "shrec19" / "mat" / "1.mat")
    assert V.shape == (4706, 3) and F.shape == (9408, 3) and F.min() == 0


@pytest.mark.parametrize(
    "text, message",
    [
        ("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", "not triangles"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n", "truncated"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "out of range"),
        ("PLY\nnonsense\n", "not an OFF file"),
        ("OFF\n3 1 0\n0 0 x\n1 0 0\n0 1 0\n3 0 1 2\n", "not numbers"),
    ],
)
def test_broken_off_files_are_named(tmp_path, text, message):
    path = tmp_path / "broken.off"
    path.write_text(text)
    with pytest.raises(InputMeshError, match=message) as info:
        read_mesh(path)
    assert str(path) in str(info.value)


def test_missing_and_unsupported_files(tmp_path):
    with pytest.raises(InputMeshError, match="does not exist"):
        read_mesh(tmp_path / "nope.off")
    (tmp_path / "x.xyz").write_text("0 0 0")
    with pytest.raises(InputMeshError, match="unsupported mesh format '.xyz'.*\\.stl"):
        read_mesh(tmp_path / "x.xyz")


def test_quad_obj_is_refused(tmp_path):
    path = tmp_path / "q.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    with pytest.raises(InputMeshError, match="not triangles"):
        read_mesh(path)
