"""Cone selection on real FAUST shapes with synthetic fuzzy matches built from ground truth."""

from pathlib import Path

import numpy as np
import pytest

from nssm.param.cones import ConeSelectionError, Cones, candidate_pairs, representative_vertices, select_cones
from nssm.errors import ConfigError, NssmError
from nssm.data.meshio import read_mesh
from nssm.geometry.topology import surface_area

FAUST = Path("/work/shared/data/faust_r/vtx_5k")
pytestmark = pytest.mark.skipif(not FAUST.exists(), reason="FAUST dev data not available")


def load_normalised(name):
    """Mesh as intake leaves it: longest bounding-box side 1."""
    V, F = read_mesh(FAUST / f"{name}.off")
    V = V - V.min(axis=0)
    return V / V.max(axis=0).max(), F


def gt_vertices(name):
    return np.loadtxt(FAUST / "corres" / f"{name}.vts", dtype=np.int64) - 1  # 1-based on disk


def a_face_of_each_vertex(F, n):
    face = np.full(n, -1, dtype=np.int64)
    for k in range(3):
        face[F[:, k]] = np.arange(len(F))
    return face


def synthetic_matches(a, b, views=3, noise=0.3, seed=0):
    """GT rows repeated over ``views`` (consistent face pairs accumulate counts) plus uniform
    random noise matches (``noise`` x as many)."""
    VA, FA = load_normalised(a)
    VB, FB = load_normalised(b)
    fa = a_face_of_each_vertex(FA, len(VA))[gt_vertices(a)]
    fb = a_face_of_each_vertex(FB, len(VB))[gt_vertices(b)]
    rng = np.random.default_rng(seed)
    k = int(noise * views * len(fa))
    src = np.concatenate([np.tile(fa, views), rng.integers(0, len(FA), k)])
    tgt = np.concatenate([np.tile(fb, views), rng.integers(0, len(FB), k)])
    return VA, FA, VB, FB, src, tgt


def heat(V, F):
    import potpourri3d as pp

    return pp.MeshHeatMethodDistanceSolver(V, F), np.sqrt(surface_area(V, F))


@pytest.fixture(scope="module")
def pair():
    return synthetic_matches("tr_reg_000", "tr_reg_001")


@pytest.fixture(scope="module")
def cones(pair):
    return select_cones(*pair)


def test_three_separated_cones(pair, cones):
    VA, FA, VB, FB, _, _ = pair
    assert isinstance(cones, Cones)
    assert cones.vertices_a.shape == cones.vertices_b.shape == (3,)
    assert cones.tau == cones.tau_requested == 0.3 and not cones.tau_lowered
    assert cones.min_separation() >= cones.tau
    assert np.allclose(cones.separation, cones.separation.T) and np.all(np.diag(cones.separation) == 0)
    assert np.allclose(cones.separation, 0.5 * (cones.separation_a + cones.separation_b))
    # each cone vertex is a vertex of the face it came from, and the vertex nearest its centroid
    for V, F, faces, verts in ((VA, FA, cones.faces_a, cones.vertices_a), (VB, FB, cones.faces_b, cones.vertices_b)):
        assert all(v in F[f] for f, v in zip(faces, verts))
        assert np.array_equal(representative_vertices(V, F, faces), verts)
        assert len(np.unique(verts)) == 3
    # the centre is the cone whose farthest other cone is nearest
    worst = cones.separation.max(axis=1)
    assert worst[cones.centre] == worst.min()
    assert cones.counts.min() >= 3  # GT pairs (3 views) outrank the count-1 noise
    assert np.all(np.diff(cones.counts) <= 0)
    assert cones.n_candidates > 1000


def test_cones_correspond_to_ground_truth(pair, cones):
    """Map each cone on A through the GT rows to B: it must land next to the cone on B."""
    VA, FA, VB, FB, _, _ = pair
    xa, xb = gt_vertices("tr_reg_000"), gt_vertices("tr_reg_001")
    solver_a, _ = heat(VA, FA)
    solver_b, norm_b = heat(VB, FB)
    for va, vb in zip(cones.vertices_a, cones.vertices_b):
        row = np.argmin(solver_a.compute_distance(int(va))[xa])  # GT row nearest the cone on A
        err = solver_b.compute_distance(int(vb))[xb[row]] / norm_b
        assert err < 0.03, f"cone ({va},{vb}) is {err:.3f} (normalised geodesic) from its ground truth"


def test_candidate_pairs_are_a_mutual_matching():
    # face 0 of A matches B faces 5 (x3) and 6 (x1); face 1 only 6 (x2); face 2 only 7 (x1)
    src = np.array([0, 0, 0, 0, 1, 1, 2])
    tgt = np.array([5, 5, 5, 6, 6, 6, 7])
    fa, fb, counts = candidate_pairs(src, tgt, 3, 8)
    assert fa.tolist() == [0, 1, 2] and fb.tolist() == [5, 6, 7] and counts.tolist() == [3, 2, 1]
    # unmatched pairs never appear, and each face is used at most once on each side
    fa, fb, counts = candidate_pairs(np.array([0, 1, 2]), np.array([4, 4, 4]), 3, 5)
    assert len(fa) == 1 and fb.tolist() == [4] and counts.tolist() == [1]


def test_too_strict_tau_is_lowered_and_recorded(pair):
    cones = select_cones(*pair, tau=3.0, tau_step=0.5, tau_min=0.5)
    assert cones.tau_lowered and cones.tau_requested == 3.0
    assert cones.tau in (2.5, 2.0, 1.5, 1.0, 0.5)
    assert cones.min_separation() >= cones.tau
    # and the next stricter threshold on the grid is indeed impossible
    with pytest.raises(ConeSelectionError):
        select_cones(*pair, tau=cones.tau + 0.5, tau_step=0.5, tau_min=cones.tau + 0.5)


def test_clustered_matches_raise_with_best_separation(pair):
    VA, FA, VB, FB, src, tgt = pair
    # keep only ground-truth matches (not the noise: it scatters on B) whose A face lies
    # within 0.05 of one point: on both shapes no 3 cones are 0.2 apart
    n_gt = 3 * len(gt_vertices("tr_reg_000"))
    src, tgt = src[:n_gt], tgt[:n_gt]
    centroid = VA[FA].mean(axis=1)
    near = np.linalg.norm(centroid[src] - centroid[src[0]], axis=1) < 0.05
    assert near.sum() >= 10
    with pytest.raises(ConeSelectionError, match=r"candidate pairs.*best separation reached") as err:
        select_cones(VA, FA, VB, FB, src[near], tgt[near], tau=0.3, tau_min=0.2)
    assert isinstance(err.value, NssmError)


def test_all_matches_on_one_face_raise(pair):
    VA, FA, VB, FB, _, _ = pair
    with pytest.raises(ConeSelectionError, match=r"only 1 candidate face pair"):
        select_cones(VA, FA, VB, FB, np.full(50, 7), np.full(50, 9))


def test_coinciding_cones_raise(pair):
    """Three matched face pairs around one vertex on each shape are three times the same cone."""
    VA, FA, VB, FB, _, _ = pair

    def faces_sharing_a_representative(V, F):
        rep = representative_vertices(V, F, np.arange(len(F)))
        v = np.flatnonzero(np.bincount(rep) >= 3)[0]
        return np.flatnonzero(rep == v)[:3]

    fa, fb = faces_sharing_a_representative(VA, FA), faces_sharing_a_representative(VB, FB)
    src, tgt = np.repeat(fa, [5, 4, 3]), np.repeat(fb, [5, 4, 3])
    with pytest.raises(ConeSelectionError, match="coincide"):
        select_cones(VA, FA, VB, FB, src, tgt, tau=0.3, tau_min=0.05)


def test_invalid_inputs_raise(pair):
    VA, FA, VB, FB, src, tgt = pair
    with pytest.raises(ConeSelectionError, match="entries"):
        select_cones(VA, FA, VB, FB, src, tgt[:-1])
    with pytest.raises(ConeSelectionError, match="face ids"):
        select_cones(VA, FA, VB, FB, np.array([0, 1, len(FA)]), np.array([0, 1, 2]))
    with pytest.raises(ConfigError):
        select_cones(VA, FA, VB, FB, src, tgt, tau=0.3, tau_min=0.0)
    with pytest.raises(ConfigError):
        select_cones(VA, FA, VB, FB, src, tgt, tau=0.1, tau_min=0.2)


def landmark_candidates(a, b, vertices_of_a, confidence):
    """Landmark face pairs at ground-truth corresponding points: the faces of A's vertices ``vertices_of_a`` and
    of their ground-truth images on B."""
    VA, FA = load_normalised(a)
    VB, FB = load_normalised(b)
    gt_a, gt_b = gt_vertices(a), gt_vertices(b)
    rows = np.array([int(np.flatnonzero(gt_a == v)[0]) for v in vertices_of_a])
    return (a_face_of_each_vertex(FA, len(VA))[gt_a[rows]], a_face_of_each_vertex(FB, len(VB))[gt_b[rows]],
            np.asarray(confidence, float))


def test_landmarks_become_the_cones_in_order_of_confidence(pair):
    VA, FA, VB, FB, src, tgt = pair
    gt_a = gt_vertices("tr_reg_000")
    # four far apart ground-truth points, the least confident of them is left out
    picks = gt_a[[0, 1500, 3000, 4500]]
    lm = landmark_candidates("tr_reg_000", "tr_reg_001", picks, [0.9, 0.5, 0.8, 0.7])
    cones = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm)
    assert cones.selection == "landmarks"
    assert sorted(cones.landmarks) == [0, 2, 3]
    assert np.array_equal(cones.faces_a, lm[0][list(cones.landmarks)])
    assert np.array_equal(cones.faces_b, lm[1][list(cones.landmarks)])
    assert cones.min_separation() >= 0.3 and cones.n_candidates == len(candidate_pairs(src, tgt, len(FA), len(FB))[0])


def test_two_landmarks_are_filled_with_a_match_cone_only_with_landmark_fill(pair, cones):
    """Two landmarks (the rest touching another part, as on TOSCA's gorilla_04): with landmark_fill both are cones
    and the third is a candidate of the matches, at least tau from both; without it all three are the matches'."""
    VA, FA, VB, FB, src, tgt = pair
    picks = gt_vertices("tr_reg_000")[[0, 3000]]
    lm = landmark_candidates("tr_reg_000", "tr_reg_001", picks, [0.6, 0.9])
    plain = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm)
    assert plain.selection == "count" and plain.landmarks == ()
    assert np.array_equal(plain.vertices_a, cones.vertices_a) and np.array_equal(plain.vertices_b, cones.vertices_b)
    filled = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm, landmark_fill=True)
    assert filled.selection == "landmarks+count" and filled.landmarks == (1, 0)  # by confidence
    assert np.array_equal(filled.faces_a[:2], lm[0][[1, 0]]) and np.array_equal(filled.faces_b[:2], lm[1][[1, 0]])
    fa, fb, _ = candidate_pairs(src, tgt, len(FA), len(FB))
    assert any(filled.faces_a[2] == a and filled.faces_b[2] == b for a, b in zip(fa, fb))
    assert filled.min_separation() >= filled.tau - 1e-9 and filled.tau == 0.3


def test_landmarks_too_close_together_leave_the_cones_to_the_matches(pair, cones):
    VA, FA, VB, FB, src, tgt = pair
    gt_a = gt_vertices("tr_reg_000")
    # three ground-truth points within a few edges of each other: never tau apart (tau is not lowered for landmarks)
    nearest_rows = np.argsort(np.linalg.norm(VA[gt_a] - VA[gt_a[100]], axis=1))
    near = np.unique(gt_a[nearest_rows[:60]])[:3]
    lm = landmark_candidates("tr_reg_000", "tr_reg_001", near, [0.9, 0.9, 0.9])
    fallback = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm)
    assert fallback.selection == "count" and fallback.landmarks == ()
    assert np.array_equal(fallback.vertices_a, cones.vertices_a) and np.array_equal(fallback.vertices_b, cones.vertices_b)


def test_landmark_cones_failing_the_layout_check_leave_the_cones_to_the_matches(pair, cones):
    VA, FA, VB, FB, src, tgt = pair
    picks = gt_vertices("tr_reg_000")[[0, 1500, 3000]]
    lm = landmark_candidates("tr_reg_000", "tr_reg_001", picks, [0.9, 0.8, 0.7])
    landmark_faces = set(lm[0].tolist())

    def refuses_landmarks(vertices_a, vertices_b, centre):
        chosen = set(representative_vertices(VA, FA, lm[0]).tolist())
        return "crushed" if set(np.asarray(vertices_a).tolist()) <= chosen else None

    fallback = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm, layout_check=refuses_landmarks)
    assert fallback.selection == "count" and not set(fallback.faces_a.tolist()) <= landmark_faces
    assert np.array_equal(fallback.vertices_a, cones.vertices_a)


def test_landmarks_a_little_closer_than_tau_are_still_the_cones_down_to_landmark_tau_min(pair, cones):
    """Three ground-truth points 0.21-0.29 sqrt(area) apart on both shapes: no landmark triple reaches tau (0.3),
    so without landmark_tau_min the cones come from the matches; with it (0.2) they are the landmarks, at a
    lowered tau that is recorded."""
    from nssm.param.cones import _Geodesics

    VA, FA, VB, FB, src, tgt = pair
    gt_a, gt_b = gt_vertices("tr_reg_000"), gt_vertices("tr_reg_001")
    geo_a, geo_b = _Geodesics(VA, FA), _Geodesics(VB, FB)

    def band(row):
        d_a, d_b = geo_a.from_vertex(gt_a[row])[gt_a], geo_b.from_vertex(gt_b[row])[gt_b]
        return set(np.flatnonzero((d_a > 0.21) & (d_a < 0.29) & (d_b > 0.21) & (d_b < 0.29)).tolist())

    # around a limb the band is one loop, whose points all lie near each other: try sources until a triple exists
    triple = next(([first, j, k] for first in range(0, len(gt_a), 250) for j in sorted(band(first))
                   for k in sorted(band(first) & band(j)) if k > j), None)
    assert triple is not None
    lm = landmark_candidates("tr_reg_000", "tr_reg_001", gt_a[triple], [0.9, 0.8, 0.7])
    strict = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm)
    assert strict.selection == "count" and np.array_equal(strict.vertices_a, cones.vertices_a)
    lowered = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm, landmark_tau_min=0.2)
    assert lowered.selection == "landmarks" and sorted(lowered.landmarks) == [0, 1, 2]
    assert lowered.tau_lowered and 0.2 - 1e-9 <= lowered.tau < 0.3 and lowered.min_separation() >= lowered.tau - 1e-9


def test_landmark_tau_above_tau_trades_confidence_for_spread(pair):
    """Two confident landmarks 0.31-0.45 sqrt(area) from the first (all on one side, like FAUST tr_reg_011's ankle,
    knee and heel) are the cones at tau 0.3; from landmark_tau 0.5 the two less confident, far apart ones are."""
    from nssm.param.cones import _Geodesics

    VA, FA, VB, FB, src, tgt = pair
    gt_a, gt_b = gt_vertices("tr_reg_000"), gt_vertices("tr_reg_001")
    geo_a, geo_b = _Geodesics(VA, FA), _Geodesics(VB, FB)

    def dist(row):  # the nearer of the two shapes' distances from ground-truth row ``row``, to every row
        return np.minimum(geo_a.from_vertex(gt_a[row])[gt_a], geo_b.from_vertex(gt_b[row])[gt_b])

    def far(row):
        return np.maximum(geo_a.from_vertex(gt_a[row])[gt_a], geo_b.from_vertex(gt_b[row])[gt_b])

    def band(row):
        return set(np.flatnonzero((dist(row) > 0.31) & (far(row) < 0.45)).tolist())

    # around a limb the band is one loop, whose points all lie near each other: try sources until a triple exists
    r0, r1, r2 = next(([first, j, k] for first in range(0, len(gt_a), 250) for j in sorted(band(first))
                       for k in sorted(band(first) & band(j)) if k > j))
    d0 = dist(r0)
    r3 = int(np.argmax(d0))
    r4 = int(np.argmax(np.minimum(d0, dist(r3))))
    lm = landmark_candidates("tr_reg_000", "tr_reg_001", gt_a[[r0, r1, r2, r3, r4]], [0.9, 0.8, 0.7, 0.6, 0.5])
    greedy = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm)
    assert greedy.selection == "landmarks" and sorted(greedy.landmarks) == [0, 1, 2]
    assert greedy.min_separation() < 0.45 + 1e-9
    spread = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm, landmark_tau=0.5)
    assert spread.selection == "landmarks" and sorted(spread.landmarks) == [0, 3, 4]
    assert spread.tau_requested == 0.5 and spread.min_separation() >= 0.5
    same = select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm, landmark_tau=0.3)
    assert np.array_equal(same.vertices_a, greedy.vertices_a) and same.tau == greedy.tau
    with pytest.raises(ConfigError, match="landmark_tau"):
        select_cones(VA, FA, VB, FB, src, tgt, landmark_pairs=lm, landmark_tau=0.01)
