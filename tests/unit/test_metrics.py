"""Tests of nssm.evaluation.metrics: exact cases on a sphere, symmetric and flipped maps, geodesics vs exact,
and ZoomOut on one FAUST pair as a sanity check of the whole Acc pipeline (marked slow)."""


import numpy as np
import pytest
from scipy.spatial import cKDTree

from nssm.data import groundtruth as gt
from nssm.evaluation import metrics as M
from nssm.geometry.geodesics import GeodesicSolver
from nssm.geometry.triangles import barycentric_interpolate
from nssm.data.meshio import read_mesh
from nssm.geometry.topology import face_areas

from conftest import REPO  # noqa: E402


@pytest.fixture(scope="module")
def sphere():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.creation.icosphere(subdivisions=3)  # 642 vertices, symmetric under x/y/z reflections
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


@pytest.fixture(scope="module")
def faust(shared_data):
    """tr_reg_000 and tr_reg_001 with their GT rows (x on 000, y and y_sym on 001) and 000's self GT."""
    root = shared_data / "faust_r"
    Va, Fa = read_mesh(root / "vtx_5k" / "tr_reg_000.off")
    Vb, Fb = read_mesh(root / "vtx_5k" / "tr_reg_001.off")
    x, y, y_sym = gt.faust_r_gt(root, "tr_reg_000", "tr_reg_001", n_vertices_x=len(Va), n_vertices_y=len(Vb))
    _, x_self, x_sym = gt.faust_r_gt(root, "tr_reg_000", "tr_reg_000", n_vertices_x=len(Va), n_vertices_y=len(Va))
    return dict(Va=Va, Fa=Fa, Vb=Vb, Fb=Fb, x=x, y=y, y_sym=y_sym, x_sym=x_sym)


def _mirror_vertex_map(V, axis):
    """Vertex id of the mirror image of every vertex (the icosphere maps onto itself exactly)."""
    d, idx = cKDTree(V).query(V * np.where(np.arange(3) == axis, -1.0, 1.0))
    assert d.max() < 1e-9
    return idx


# ---------------------------------------------------------------- basics


def test_identity_map_points_are_the_vertices(sphere):
    V, F = sphere
    face, bary = M.identity_map(len(V), F)
    assert face.dtype == np.int64 and bary.shape == (len(V), 3)
    np.testing.assert_allclose(barycentric_interpolate(V, F, face, bary), V, atol=0)
    with pytest.raises(ValueError, match="used by no face"):
        M.identity_map(len(V) + 1, F)


def test_cumulative_curve():
    errors = np.array([0.0, 0.1, 0.2, 0.2, 0.5])
    np.testing.assert_allclose(M.cumulative_curve(errors, [0.0, 0.15, 0.2, 0.49, 1.0]), [0.2, 0.4, 0.8, 0.8, 1.0])
    assert M.cumulative_curve([], [0.1]).tolist() == [0.0]


def test_project_to_surface_recovers_points(sphere):
    V, F = sphere
    rng = np.random.default_rng(1)
    face = rng.integers(0, len(F), 200)
    bary = rng.dirichlet(np.ones(3), 200)
    P = barycentric_interpolate(V, F, face, bary)
    f2, b2 = M.project_to_surface(V, F, P)
    np.testing.assert_allclose(barycentric_interpolate(V, F, f2, b2), P, atol=1e-12)


# ---------------------------------------------------------------- identity: Acc = Bij = Inv = 0


def test_identity_scores_zero_on_sphere(sphere):
    V, F = sphere
    ident = M.identity_map(len(V), F)
    rows = np.arange(len(V))
    mirror = _mirror_vertex_map(V, 0)
    acc = M.accuracy(V, F, ident, rows, rows, mirror)
    assert acc.acc == 0.0 and acc.acc_sym == 0.0 and acc.acc_flip == 0.0
    assert acc.errors_sym.mean() > 0.2  # the mirror GT is far from the identity
    for mode in ("project", "nearest"):
        assert M.bijectivity(V, F, F, ident, ident, mode=mode).bij < 1e-12
    inv = M.inversions(F, V, F, ident)
    assert inv.inv == 0.0 and not inv.degenerate.any()


def test_identity_scores_zero_on_faust(faust):
    V, F = faust["Vb"], faust["Fb"]
    ident = M.identity_map(len(V), F)
    rows = faust["y"][::10]
    acc = M.accuracy(V, F, ident, rows, rows, faust["y_sym"][::10])
    assert acc.acc == 0.0 and acc.acc_sym == 0.0
    assert M.bijectivity(V, F, F, ident, ident, vertices=np.arange(0, len(V), 10)).bij < 1e-12
    assert M.inversions(F, V, F, ident).inv == 0.0
    # The paper's literal "hit face" normal misjudges a few triangles on sharp creases.
    assert M.inversions(F, V, F, ident, target_normal="face").inv < 0.005


# ---------------------------------------------------------------- known non-zero values


def test_rotation_accuracy_and_bijectivity_match_analytic(sphere):
    """Map the unit sphere by a rotation about z: every error is the great-circle angle."""
    V, F = sphere
    theta = 0.3
    R = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    rotated = M.project_to_surface(V, F, V @ R.T)
    ident = M.identity_map(len(V), F)
    Vn = V / np.linalg.norm(V, axis=1, keepdims=True)
    exact = np.arccos(np.clip(np.einsum("ij,ij->i", Vn, Vn @ R.T), -1, 1))
    area = face_areas(V, F).sum()  # the polyhedron, slightly below 4π
    rows = np.arange(len(V))
    acc = M.accuracy(V, F, rotated, rows, rows)
    assert acc.acc == pytest.approx(exact.mean() / np.sqrt(area), rel=0.05)
    # forward rotation, backward identity: the round trip moves each vertex by the rotation
    assert M.bijectivity(V, F, F, rotated, ident).bij == pytest.approx(acc.acc, rel=0.05)
    # forward and inverse rotation: the round trip comes back (up to piecewise-linear interpolation)
    back = M.project_to_surface(V, F, V @ R)
    assert M.bijectivity(V, F, F, rotated, back).bij < 0.1 * acc.acc
    assert M.inversions(F, V, F, rotated).inv == 0.0


def test_bij_on_a_random_subset_estimates_the_whole_mean(sphere):
    """A rotation about z moves vertices by an angle that grows towards the equator; a third of the vertices,
    chosen by the seeded sample, gives the mean of all of them within a few percent."""
    V, F = sphere
    assert M.bijectivity_sample(len(V), 642) is None and M.bijectivity_sample(len(V), 0) is None
    subset = M.bijectivity_sample(len(V), 214)
    assert len(subset) == 214 and np.array_equal(subset, np.unique(subset)) and subset.max() < len(V)
    assert np.array_equal(subset, M.bijectivity_sample(len(V), 214))  # the same vertices every run
    theta = 0.3
    R = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    rotated = M.project_to_surface(V, F, V @ R.T)
    ident = M.identity_map(len(V), F)
    whole = M.bijectivity(V, F, F, rotated, ident)
    part = M.bijectivity(V, F, F, rotated, ident, vertices=subset)
    assert whole.errors.std() > 0.2 * whole.bij  # the errors differ from vertex to vertex
    assert np.array_equal(part.vertices, subset) and np.allclose(part.errors, whole.errors[subset])
    assert part.bij == pytest.approx(whole.bij, rel=0.05)


def test_compose_maps_on_some_rows_is_those_rows_of_the_whole(sphere):
    """Bij on a subset composes only the subset's round trips; each row must be what the whole gives it."""
    V, F = sphere
    theta = 0.3
    R = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    rotated = M.project_to_surface(V, F, V @ R.T)
    back = M.project_to_surface(V, F, V @ R)
    rows = np.array([5, 0, 77, 300, 5])  # any order, repeats allowed
    for mode in ("project", "nearest"):
        face, bary = M.compose_maps(V, F, F, rotated, back, mode=mode)
        face_r, bary_r = M.compose_maps(V, F, F, rotated, back, mode=mode, rows=rows)
        assert face_r.shape == (5,) and bary_r.shape == (5, 3)
        assert np.array_equal(face_r, face[rows]) and np.allclose(bary_r, bary[rows])


def test_fold_flips_the_folded_half(sphere):
    """(x, y, z) → (x, y, |z|) reflects the lower half onto the upper: those triangles are flipped."""
    V, F = sphere
    fold = np.where(V[:, 2] < 0, _mirror_vertex_map(V, 2), np.arange(len(V)))
    inv = M.inversions(F, V, F, M.vertex_map_to_dense(fold, len(V), F))
    below = V[F, 2] < -1e-12
    lower, upper = below.all(axis=1).mean(), below.any(axis=1).mean()
    assert 0.4 < lower <= inv.inv <= upper < 0.6
    assert inv.flipped[below.all(axis=1)].all() and not inv.flipped[~below.any(axis=1)].any()


def test_reflected_cap_counts_its_share(sphere):
    """Mirror a polar cap in x (z > 0.5 only): the cap's triangles flip, the rest does not."""
    V, F = sphere
    in_cap = V[:, 2] > 0.5
    cap_map = np.where(in_cap, _mirror_vertex_map(V, 0), np.arange(len(V)))
    inv = M.inversions(F, V, F, M.vertex_map_to_dense(cap_map, len(V), F))
    inside, touching = in_cap[F].all(axis=1), in_cap[F].any(axis=1)
    assert inside.mean() <= inv.inv <= touching.mean()
    assert inv.flipped[inside].all() and not inv.flipped[~touching].any()
    assert inv.inv == pytest.approx(inside.mean(), abs=0.5 * (touching.mean() - inside.mean()) + 1e-9)


def test_mirror_map_on_faust(faust):
    """tr_reg_000 onto itself through its .sym.vts: large direct error, ~0 symmetry-tolerant error."""
    V, F, x, x_sym = faust["Va"], faust["Fa"], faust["x"], faust["x_sym"]
    # every vertex → the symmetric partner of the nearest GT vertex
    _, nearest_row = cKDTree(V[x]).query(V)
    mirror = M.vertex_map_to_dense(x_sym[nearest_row], len(V), F)
    rows = np.arange(0, len(x), 4)
    acc = M.accuracy(V, F, mirror, x[rows], x[rows], x_sym[rows])
    assert acc.acc > 0.2
    assert acc.acc_sym < 0.01 and acc.acc_flip < 0.01
    assert np.median(acc.errors_tolerant) == 0.0
    # A left-right mirror reverses orientation almost everywhere. Half of the mapped triangles
    # collapse (vertices outside the GT snap to the same partner) and have no orientation.
    inv = M.inversions(F, V, F, mirror)
    assert inv.inv > 0.3
    assert inv.flipped.sum() / (~inv.degenerate).sum() > 0.8


# ---------------------------------------------------------------- geodesics


def test_heat_geodesics_agree_with_exact(faust):
    V, F = faust["Vb"], faust["Fb"]
    rng = np.random.default_rng(0)
    sources = faust["y"][rng.choice(len(faust["y"]), 4, replace=False)]
    vertex = np.repeat(sources, 300)
    face = rng.integers(0, len(F), len(vertex))
    bary = rng.dirichlet(np.ones(3), len(vertex))
    heat = GeodesicSolver(V, F).point_to_vertex(face, bary, vertex)
    exact = GeodesicSolver(V, F, method="exact").point_to_vertex(face, bary, vertex)
    far = exact > 0.05 * exact.max()
    rel = np.abs(heat - exact)[far] / exact[far]
    # measured with t_coef 0.5: median 1.8 %, 95th percentile 4.9 %, max 9.5 %
    assert np.median(rel) < 0.03 and np.percentile(rel, 95) < 0.08
    # in the range that decides accuracy curves (< 0.2 sqrt(area)) the absolute error is small
    sqrt_area = np.sqrt(face_areas(V, F).sum())
    near = exact < 0.2 * sqrt_area
    assert near.sum() > 50
    assert np.abs(heat - exact)[near].max() / sqrt_area < 0.02


def test_disconnected_components_fall_back_to_euclidean(sphere):
    V, F = sphere
    V2 = np.vstack([V, V + [5.0, 0, 0]])
    F2 = np.vstack([F, F + len(V)])
    solver = GeodesicSolver(V2, F2)
    assert solver.n_components == 2
    face, bary = M.identity_map(len(V2), F2)
    far_vertex = np.array([len(V)], dtype=np.int64)  # vertex 0 of the copy
    d = solver.point_to_vertex(face[:1], bary[:1], far_vertex)
    assert d[0] == pytest.approx(np.linalg.norm(V2[0] - V2[len(V)]))


def test_bad_map_is_rejected(sphere):
    V, F = sphere
    face, bary = M.identity_map(len(V), F)
    with pytest.raises(ValueError, match="face ids span"):
        M.accuracy(V, F, (face + len(F), bary), [0], [0])
    with pytest.raises(ValueError, match="expected face"):
        M.inversions(F, V, F, (face[:-1], bary))
    with pytest.raises(ValueError, match="vertex map ids"):
        M.vertex_map_to_dense(np.array([len(V)]), len(V), F)


# ---------------------------------------------------------------- ZoomOut (pyFM)


@pytest.mark.slow
def test_zoomout_accuracy_is_a_few_hundredths(faust):
    """ZoomOut 4 → 50 eigenvectors from a WKS-fitted 4×4 map, tr_reg_000 → tr_reg_001.

    Measured: symmetry-tolerant Acc 0.018 (about 20 s). The literature reports a few hundredths
    on FAUST_r for ZoomOut.
    """
    pytest.importorskip("pyFM")
    from pyFM.functional import FunctionalMapping
    from pyFM.mesh import TriMesh

    Va, Fa, Vb, Fb = faust["Va"], faust["Fa"], faust["Vb"], faust["Fb"]
    # pyFM's p2p map goes mesh2 → mesh1, so mesh1 is the target.
    fm = FunctionalMapping(TriMesh(Vb, Fb), TriMesh(Va, Fa))
    fm.preprocess(n_descr=100, descr_type="WKS", k_process=60, k_descr=60, subsample_step=5)
    fm.fit(K=(4, 4), w_descr=1.0, w_lap=1e-2, w_dcomm=1e-1, w_orient=0)
    fm_zo = fm.zoomout_refine(nit=46, step=1, subsample=1000)
    assert fm_zo.shape == (50, 50)
    dense = M.vertex_map_to_dense(fm.get_p2p(FM=fm_zo), len(Vb), Fb)
    rows = np.arange(0, len(faust["x"]), 5)
    acc = M.accuracy(Vb, Fb, dense, faust["x"][rows], faust["y"][rows], faust["y_sym"][rows])
    assert 0.005 < acc.acc_sym < 0.06


def test_toy_ground_truth_is_a_clean_bijection():
    """The generated toy pair's dense GT (when present): no flips, round trip ≈ identity."""
    from nssm.data.groundtruth import toy_dense_gt

    toy = REPO / "data" / "toy"
    paths = [toy / f"creature_{n}.off" for n in "AB"] + [toy / f"creature_{a}_to_creature_{b}.gt.txt" for a, b in ("AB", "BA")]
    if not all(p.is_file() for p in paths):
        pytest.skip("toy dataset not generated yet")
    (Va, Fa), (Vb, Fb) = read_mesh(paths[0]), read_mesh(paths[1])
    ab = toy_dense_gt(paths[2], n_vertices=len(Va), n_faces=len(Fb))
    ba = toy_dense_gt(paths[3], n_vertices=len(Vb), n_faces=len(Fa))
    assert M.inversions(Fa, Vb, Fb, ab).inv < 0.001 and M.inversions(Fb, Va, Fa, ba).inv < 0.001
    sample = np.arange(0, len(Va), 5)
    # measured 3e-4 ("project"); "nearest" quantises to B's vertices: 6e-3
    assert M.bijectivity(Va, Fa, Fb, ab, ba, vertices=sample).bij < 0.002


def test_shrec19_track_errors_known_answers():
    """The track's rule on a flat strip: identity -> 0; a shift by one column -> edge length / diameter."""
    n = 6  # a 6 x 2 strip of unit squares, vertex (i, j) = i + n * j
    V = np.array([[i, j, 0.0] for j in range(2) for i in range(n)], dtype=np.float64)
    F = np.array([f for i in range(n - 1) for f in ([i, i + 1, i + n], [i + 1, i + n + 1, i + n])], dtype=np.int64)
    x = np.arange(len(V))
    identity = M.identity_map(len(V), F)
    np.testing.assert_allclose(M.shrec19_track_errors(V, F, identity, x, x), 0.0)
    # every vertex mapped one column to the right (the last column stays): errors 1 / diameter
    target = np.array([min(i + 1, n - 1) + n * j for j in range(2) for i in range(n)])
    shifted = M.vertex_map_to_dense(target, len(V), F)
    e = M.shrec19_track_errors(V, F, shifted, x, x)
    # P = columns 1..5, Q = all vertices. The diagonals join (i+1, 0) and (i, 1), so they shorten
    # (0, 1) -> (5, 0) to 5 but not (0, 0) -> (5, 1): 5 along + 1 up = 6 is the largest P x Q distance
    diameter = 6.0
    expected = np.where(np.isin(np.arange(len(V)) % n, [n - 1]), 0.0, 1.0) / diameter
    np.testing.assert_allclose(e, expected, atol=1e-12)
