"""The shipped toy pair (data/toy) is a clean genus-0 pair with a valid, accurate dense ground truth,
regenerates (to 1e-9), and is asymmetric enough that a left/right flipped map is clearly wrong."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nssm.data import toy
from nssm.geometry.triangles import barycentric_interpolate
from nssm.errors import DatasetError
from nssm.data.groundtruth import toy_dense_gt
from nssm.data.meshio import read_mesh
from nssm.geometry.topology import signed_volume, surface_area

TOY = Path(__file__).resolve().parents[2] / "data" / "toy"
FILES = ("creature_A.off", "creature_B.off", "creature_A_to_creature_B.gt.txt",
         "creature_B_to_creature_A.gt.txt", "pairs.txt")


@pytest.fixture(scope="module")
def pair():
    VA, FA = read_mesh(TOY / "creature_A.off")
    VB, FB = read_mesh(TOY / "creature_B.off")
    fab, bab = toy_dense_gt(TOY / "creature_A_to_creature_B.gt.txt", n_vertices=len(VA), n_faces=len(FB))
    fba, bba = toy_dense_gt(TOY / "creature_B_to_creature_A.gt.txt", n_vertices=len(VB), n_faces=len(FA))
    return {
        "A": (VA, FA), "B": (VB, FB),
        "root_A": np.sqrt(surface_area(VA, FA)), "root_B": np.sqrt(surface_area(VB, FB)),
        # GT images as 3D points: of A's vertices on B, and of B's vertices on A
        "A_on_B": barycentric_interpolate(VB, FB, fab, bab), "B_on_A": barycentric_interpolate(VA, FA, fba, bba),
        "gt_AB": (fab, bab), "gt_BA": (fba, bba),
    }


def test_files_small_and_pair_list():
    sizes = {name: (TOY / name).stat().st_size for name in FILES}
    assert sum(sizes.values()) < 1_000_000, sizes
    assert (TOY / "pairs.txt").read_text() == "creature_A\tcreature_B\n"
    for name in FILES[2:4]:
        assert (TOY / name).read_text().startswith("# face b0 b1 b2")
    lines = (TOY / "creature_A.off").read_text().splitlines()
    nv, nf, ne = map(int, lines[1].split())
    assert lines[0] == "OFF" and ne == 0 and len(lines) == 2 + nv + nf
    assert lines[2 + nv].startswith("3 ")


@pytest.mark.parametrize("side, n_expected", [("A", 2500), ("B", 3000)])
def test_mesh_is_closed_oriented_genus0(pair, side, n_expected):
    V, F = pair[side]
    assert abs(len(V) - n_expected) < 0.1 * n_expected
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    edges, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    assert (counts == 2).all(), "every edge must be in exactly two faces"
    assert len(np.unique(directed, axis=0)) == len(directed), "each directed edge once: consistent orientation"
    assert len(V) - len(edges) + len(F) == 2, "Euler characteristic of a sphere"
    assert len(np.unique(F)) == len(V), "no unreferenced vertices"
    assert len(np.unique(np.sort(F, axis=1), axis=0)) == len(F), "no duplicate faces"
    assert signed_volume(V, F) > 0, "outward orientation"
    assert toy.min_face_angles(V, F).min() > 15.0, "decent triangle quality"
    rep = toy.check_closed_genus0(V, F, side)  # the generator's own check agrees (connected, genus 0)
    assert rep["n_components"] == 1 and rep["genus"] == 0
    assert not toy.self_intersecting_faces(V, F).any()


def test_connectivity_differs_and_vertex_ids_carry_no_hint(pair):
    (VA, _), (VB, _) = pair["A"], pair["B"]
    assert len(VA) != len(VB)
    n = min(len(VA), len(VB))
    # were ids aligned, vertex i of A would map near vertex i of B
    same_id = np.linalg.norm(pair["A_on_B"][:n] - VB[:n], axis=1).mean() / pair["root_B"]
    assert same_id > 0.1


def test_vertices_lie_on_the_exact_surfaces(pair):
    (VA, _), (VB, _) = pair["A"], pair["B"]
    U = VA / toy.SCALE  # A is a radial graph: a vertex's direction is its sphere coordinate
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    np.testing.assert_allclose(toy.creature_surface(U), VA, atol=1e-12)
    # the GT point of each A vertex on B is the posed vertex, up to B's chord error
    residual = np.linalg.norm(pair["A_on_B"] - toy.pose(VA), axis=1) / pair["root_B"]
    assert residual.mean() < 1e-3 and residual.max() < 1e-2
    residual = np.linalg.norm(toy.pose(pair["B_on_A"]) - VB, axis=1) / pair["root_B"]
    assert residual.mean() < 1e-3 and residual.max() < 1e-2


def test_gt_barycentrics_are_valid(pair):
    for key, target in (("gt_AB", "B"), ("gt_BA", "A")):
        face, bary = pair[key]
        assert face.min() >= 0 and face.max() < len(pair[target][1])
        assert (bary >= -1e-9).all()
        np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-12)


def test_round_trip_returns_near_the_start(pair):
    (VA, FA), (VB, FB) = pair["A"], pair["B"]
    # A -> B -> A: interpolate B's GT images on A at the GT point of each A vertex
    back_a = barycentric_interpolate(pair["B_on_A"], FB, *pair["gt_AB"])
    back_b = barycentric_interpolate(pair["A_on_B"], FA, *pair["gt_BA"])
    err_a = np.linalg.norm(back_a - VA, axis=1) / pair["root_A"]
    err_b = np.linalg.norm(back_b - VB, axis=1) / pair["root_B"]
    assert err_a.mean() < 3e-3 and err_b.mean() < 3e-3
    assert err_a.max() < 3e-2 and err_b.max() < 3e-2


def test_mirror_map_is_clearly_wrong(pair):
    (VA, FA), (VB, FB) = pair["A"], pair["B"]
    flip = np.array([1.0, 1.0, -1.0])
    # A is not mirror symmetric: reflected A leaves A's surface (ear and tail), by far more than
    # the meshes' chord error
    _, _, off_a = toy.closest_points(VA * flip, VA, FA)
    _, _, off_b = toy.closest_points(VB * flip, VB, FB)
    assert off_a.max() / pair["root_A"] > 0.05 and off_b.max() / pair["root_B"] > 0.05
    # the left/right flipped map A -> B: each A vertex goes where its mirror image on A goes
    face, bary, _ = toy.closest_points(VA * flip, VA, FA)
    mirrored = barycentric_interpolate(pair["A_on_B"], FA, face, bary)
    mirror_err = np.linalg.norm(mirrored - pair["A_on_B"], axis=1).mean() / pair["root_B"]
    back_a = barycentric_interpolate(pair["B_on_A"], FB, *pair["gt_AB"])
    gt_err = np.linalg.norm(back_a - VA, axis=1).mean() / pair["root_A"]
    assert mirror_err > 0.05 and mirror_err > 20 * gt_err


def test_pose_is_smooth_injective_and_not_isometric(pair):
    VA, FA = pair["A"]
    h = 1e-5
    J = np.stack([(toy.pose(VA + h * e) - toy.pose(VA - h * e)) / (2 * h) for e in np.eye(3)], axis=2)
    assert np.linalg.det(J).min() > 0.1, "locally injective on the creature"
    stretch = np.linalg.svd(J, compute_uv=False)
    assert stretch.max() > 1.2, "stretches somewhere by more than 20%"
    assert surface_area(*pair["B"]) / surface_area(VA, FA) > 1.1, "area changes: not an isometry"


def _parse_off(path):
    lines = path.read_text().splitlines()
    nv, nf, _ = map(int, lines[1].split())
    V = np.array([[float(x) for x in line.split()] for line in lines[2:2 + nv]])
    F = np.array([[int(x) for x in line.split()] for line in lines[2 + nv:2 + nv + nf]])
    return lines[:2], V, F


def _parse_gt(path):
    lines = path.read_text().splitlines()
    rows = [line.split() for line in lines[1:]]
    return lines[0], np.array([int(r[0]) for r in rows]), np.array([[float(x) for x in r[1:]] for r in rows])


def test_regeneration_matches_the_stored_files(tmp_path):
    """The generator still makes the shipped pair: same header lines, counts, faces and ground-truth face
    ids exactly; coordinates and barycentrics to 1e-9 (the last bits of floating-point output differ
    between machines and BLAS builds, so a byte comparison is not portable).

    It runs the shipped command, data/toy/make_toy.py, in a fresh process, as the files were made: inside the
    long test process the same generator twice made creature_A with 2484 vertices instead of 2506 (two full
    `make test` runs of fresh clones), and a fresh process has never differed (49 runs, idle and with six busy
    loops on two cores). The cause was not found; see _one_meshlab_thread."""
    done = subprocess.run([sys.executable, str(TOY / "make_toy.py"), "--out", str(tmp_path)],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(TOY.parents[1])})
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "pairs.txt").read_bytes() == (TOY / "pairs.txt").read_bytes()
    for name in FILES[:2]:
        head, V, F = _parse_off(tmp_path / name)
        head0, V0, F0 = _parse_off(TOY / name)
        assert head == head0, f"{name}: header differs"
        np.testing.assert_array_equal(F, F0, err_msg=f"{name}: faces differ on regeneration")
        np.testing.assert_allclose(V, V0, rtol=0, atol=1e-9, err_msg=f"{name}: vertices differ on regeneration")
    for name in FILES[2:4]:
        head, face, bary = _parse_gt(tmp_path / name)
        head0, face0, bary0 = _parse_gt(TOY / name)
        assert head == head0
        np.testing.assert_array_equal(face, face0, err_msg=f"{name}: ground-truth faces differ on regeneration")
        np.testing.assert_allclose(bary, bary0, rtol=0, atol=1e-9, err_msg=f"{name}: barycentrics differ")


def test_written_correspondence_reads_back(tmp_path):
    face = np.array([0, 5, 2])
    bary = np.array([[1.0, 0.0, 0.0], [0.2, 0.3, 0.5], [1 / 3, 1 / 3, 1 / 3]])
    toy.write_correspondence(tmp_path / "x.gt.txt", face, bary, "X", "Y")
    f2, b2 = toy_dense_gt(tmp_path / "x.gt.txt", n_vertices=3, n_faces=6)
    np.testing.assert_array_equal(f2, face)
    np.testing.assert_array_equal(b2, bary)  # %.17g round-trips doubles exactly
    assert not list(tmp_path.glob(".*tmp*")), "no temp file left behind"


def test_check_closed_genus0_refuses_broken_meshes(pair):
    V, F = pair["A"]
    with pytest.raises(DatasetError, match="genus-0"):
        toy.check_closed_genus0(V, F[1:], "holed")  # one face removed: a boundary loop
    with pytest.raises(DatasetError, match="inwards"):
        toy.check_closed_genus0(V, F[:, ::-1], "flipped")
    with pytest.raises(DatasetError, match="genus-0"):
        toy.check_closed_genus0(V, np.concatenate([F, F[:1]]), "duplicate face")
