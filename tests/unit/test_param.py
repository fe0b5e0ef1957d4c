"""Cut through three cones onto the square, then Tutte + SLIM: FAUST, an icosphere, failures."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

import nssm.param.slim as param_module
from nssm.param.cones import select_cones
from nssm.param.cut import (
    CORNER_A,
    CORNER_B,
    CORNER_B2,
    CORNER_C,
    CutError,
    CutGuide,
    cut_to_square,
    matched_cut_guide,
    twin_residual,
)
from nssm.data.meshio import read_mesh
from nssm.param.slim import ParameterisationError, parameterise, signed_areas
from nssm.geometry.topology import boundary_loops, mesh_report, signed_volume, surface_area

FAUST = Path("/work/shared/data/faust_r/vtx_5k")
CORNERS = np.stack([CORNER_A, CORNER_B, CORNER_C, CORNER_B2])


def load_normalised(name):
    V, F = read_mesh(FAUST / f"{name}.off")
    V = V - V.min(axis=0)
    return V / V.max(axis=0).max(), F


def faust_cones(a="tr_reg_000", b="tr_reg_001", views=3, noise=0.3, seed=0):
    """Cones from synthetic fuzzy matches: GT rows (1-based .vts) over ``views`` plus noise."""
    meshes, faces = [], []
    for name in (a, b):
        V, F = load_normalised(name)
        face_of_vertex = np.full(len(V), -1)
        for k in range(3):
            face_of_vertex[F[:, k]] = np.arange(len(F))
        gt = np.loadtxt(FAUST / "corres" / f"{name}.vts", dtype=np.int64) - 1
        meshes.append((V, F))
        faces.append(np.tile(face_of_vertex[gt], views))
    rng = np.random.default_rng(seed)
    k = int(noise * len(faces[0]))
    src = np.concatenate([faces[0], rng.integers(0, len(meshes[0][1]), k)])
    tgt = np.concatenate([faces[1], rng.integers(0, len(meshes[1][1]), k)])
    (VA, FA), (VB, FB) = meshes
    return VA, FA, VB, FB, select_cones(VA, FA, VB, FB, src, tgt)


@pytest.fixture(scope="module")
def faust():
    if not FAUST.exists():
        pytest.skip("FAUST dev data not available")
    VA, FA, VB, FB, cones = faust_cones()
    out = []
    for V, F, verts in ((VA, FA, cones.vertices_a), (VB, FB, cones.vertices_b)):
        cut = cut_to_square(V, F, verts, cones.centre)
        out.append((V, F, cut, parameterise(cut)))
    return cones, out


def check_cut(V, F, cut):
    """Everything a SquareCut promises, independent of the mesh."""
    n = len(V)
    cones = cut.cones
    others = [int(cones[i]) for i in range(3) if i != cut.centre]
    # face order (and winding) kept; first copies keep their id
    assert cut.F.shape == F.shape
    assert np.array_equal(cut.vertex_origin[cut.F], F)
    assert np.array_equal(cut.vertex_origin[:n], np.arange(n))
    assert np.array_equal(cut.V, V[cut.vertex_origin])
    # paths: centre -> cone0 and centre -> cone1, edge paths, sharing only the centre
    assert cut.path0[0] == cut.path1[0] == cones[cut.centre]
    assert cut.path0[-1] == others[0] and cut.path1[-1] == others[1]
    edges = {tuple(sorted(e)) for e in np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]).tolist()}
    for path in (cut.path0, cut.path1):
        assert all(tuple(sorted(e)) in edges for e in zip(path[:-1].tolist(), path[1:].tolist()))
        assert len(np.unique(path)) == len(path)
    assert set(cut.path0.tolist()) & set(cut.path1.tolist()) == {int(cones[cut.centre])}
    # the cut mesh is a disk whose only boundary is the ordered loop
    rep = mesh_report(cut.V, cut.F)
    assert rep["n_components"] == 1 and rep["genus"] == 0 and rep["n_boundary_loops"] == 1
    assert rep["euler_characteristic"] == 1
    assert set(boundary_loops(cut.F)[0].tolist()) == set(cut.boundary.tolist())
    assert len(cut.V) - n == len(cut.path0) + len(cut.path1) - 3
    # boundary on the square, corners at the cones
    uv = cut.boundary_uv
    assert np.allclose(np.abs(uv).max(axis=1), 1.0, atol=1e-15, rtol=0)
    assert np.array_equal(cut.vertex_origin[cut.corners], [others[0], cones[cut.centre], others[1], cones[cut.centre]])
    pos = {v: i for i, v in enumerate(cut.boundary.tolist())}
    assert np.array_equal(uv[[pos[v] for v in cut.corners.tolist()]], CORNERS)
    assert cut.boundary[0] == cut.corners[3]  # the loop starts at b'
    # twins: same input vertex, consistent with the -90 degree rotations to 1e-9
    assert np.array_equal(cut.vertex_origin[cut.twins[:, 0]], cut.vertex_origin[cut.twins[:, 1]])
    assert len(np.unique(cut.twins)) == cut.twins.size == len(cut.boundary) - 2
    full = np.zeros((len(cut.V), 2))
    full[cut.boundary] = uv
    assert twin_residual(full, cut) <= 1e-9
    about_a = np.all(cut.twin_pivot == CORNER_A, axis=1)
    about_c = np.all(cut.twin_pivot == CORNER_C, axis=1)
    assert np.all(about_a | about_c)
    p, q = full[cut.twins[:, 0]], full[cut.twins[:, 1]]
    assert np.allclose(p[about_a, 1], 1) and np.allclose(q[about_a, 0], -1)  # top -> left
    assert np.allclose(p[about_c, 1], -1) and np.allclose(q[about_c, 0], 1)  # bottom -> right


def check_param(cut, result):
    uv, r = result.uv, result.report
    assert uv.shape == (len(cut.V), 2) and np.isfinite(uv).all()
    sa = signed_areas(uv, cut.F)
    assert r.n_flipped == 0 and sa.min() > 0 and r.min_signed_area == sa.min()
    # no flips + boundary traversed once around the square => the triangles tile it exactly
    assert np.isclose(sa.sum(), 4.0, rtol=1e-10)
    assert np.array_equal(uv[cut.boundary], cut.boundary_uv) and r.boundary_max_error == 0.0
    assert np.array_equal(uv[cut.corners], CORNERS)
    assert r.twin_max_error <= 1e-9 and twin_residual(uv, cut) <= 1e-9
    assert np.isclose(result.scale**2 * surface_area(cut.V, cut.F), 4.0)
    for stats in (r.area_distortion, r.conformal_distortion):
        assert set(stats) == {"mean", "max", "p50", "p90", "p95", "p99"}
        assert 1.0 <= stats["p50"] <= stats["p90"] <= stats["p99"] <= stats["max"]
    assert len(r.slim_energy) == r.slim_iterations + 1
    assert r.tutte_min_signed_area > 0


def test_faust_cut_and_slim(faust):
    cones, shapes = faust
    for V, F, cut, result in shapes:
        assert signed_volume(V, F) > 0  # outward faces: counter-clockwise UV is orientation preserving
        check_cut(V, F, cut)
        check_param(cut, result)
        r = result.report
        assert not r.fallback and r.slim_iterations >= 10
        # SLIM lowers the energy by orders of magnitude from the crushed Tutte start
        assert r.symmetric_dirichlet < 60 and r.symmetric_dirichlet < 1e-2 * r.tutte_symmetric_dirichlet
        assert r.slim_energy[-1] == pytest.approx(r.symmetric_dirichlet)
        assert r.boundary_drift < 1e-4
        assert result.report.as_dict()["n_flipped"] == 0


def test_match_face_ids_stay_valid(faust):
    """A surface point (face, barycentric) of the input is the same point on the cut mesh."""
    cones, shapes = faust
    V, F, cut, _ = shapes[0]
    rng = np.random.default_rng(1)
    faces = rng.integers(0, len(F), 100)
    bary = rng.dirichlet(np.ones(3), 100)
    before = np.einsum("ij,ijk->ik", bary, V[F[faces]])
    after = np.einsum("ij,ijk->ik", bary, cut.V[cut.F[faces]])
    assert np.array_equal(before, after)
    assert np.array_equal(cut.vertex_origin[cut.corners[[0, 2]]], np.delete(cones.vertices_a, cones.centre))


def icosphere_cut(subdivisions=3):
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    dirs = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    cones = np.argmax(V @ dirs.T, axis=0)  # three cones 90 degrees apart
    return V, F, cut_to_square(V, F, cones, 1)


def test_icosphere_known_geometry():
    V, F, cut = icosphere_cut()
    assert mesh_report(V, F)["genus"] == 0 and mesh_report(V, F)["n_boundary_loops"] == 0
    check_cut(V, F, cut)
    # the cut only duplicates vertices: the area is the sphere's, to rounding
    assert surface_area(cut.V, cut.F) == pytest.approx(surface_area(V, F), rel=1e-12)
    assert surface_area(cut.V, cut.F) == pytest.approx(4 * np.pi, rel=0.02)
    # each path is a quarter great circle (length pi/2) up to the mesh's zig-zag
    for path in (cut.path0, cut.path1):
        length = np.linalg.norm(np.diff(V[path], axis=0), axis=1).sum()
        assert np.pi / 2 * 0.99 <= length <= np.pi / 2 * 1.15
    result = parameterise(cut)
    check_param(cut, result)
    r = result.report
    assert not r.fallback and r.slim_iterations <= 60
    # a round sphere maps with moderate distortion, concentrated where the sphere's uniform
    # curvature is gathered into the cones (measured: energy 7.1, conformal p50 1.7 / p90 4.8,
    # area p50 1.67 / p90 2.3)
    assert r.symmetric_dirichlet < 8.0
    assert r.conformal_distortion["p50"] < 2.0 and r.conformal_distortion["p90"] < 6.0
    assert r.area_distortion["p50"] < 2.0 and r.area_distortion["p90"] < 3.0


def test_cut_rejects_bad_input():
    V, F, _ = icosphere_cut(2)
    with pytest.raises(CutError, match="coincide"):
        cut_to_square(V, F, [0, 0, 5], 0)
    with pytest.raises(CutError, match="out of range"):
        cut_to_square(V, F, [0, 1, len(V)], 0)
    with pytest.raises(CutError, match="boundary edges"):
        cut_to_square(V, F[1:], [0, 1, 5], 0)
    torus = trimesh.creation.torus(1.0, 0.3)
    Vt, Ft = np.asarray(torus.vertices, dtype=np.float64), np.asarray(torus.faces, dtype=np.int64)
    with pytest.raises(CutError, match="genus-0"):
        cut_to_square(Vt, Ft, [0, 10, 20], 0)
    with pytest.raises(CutError, match="directed edge"):
        cut_to_square(V, np.concatenate([F[:1, ::-1], F[1:]]), [0, 1, 5], 0)


def test_slim_flips_fall_back_to_tutte(monkeypatch):
    _, _, cut = icosphere_cut(2)

    def flipping_slim(V, F, uv0, *args):
        return uv0 * np.array([-1.0, 1.0]), [1.0, 0.5]  # mirror: every triangle flips

    monkeypatch.setattr(param_module, "_run_slim", flipping_slim)
    result = parameterise(cut)
    assert result.report.fallback and "flipped" in result.report.fallback_reason
    assert np.array_equal(result.uv, result.uv_tutte)
    check_param(cut, result)


def test_flipped_tutte_raises(monkeypatch):
    _, _, cut = icosphere_cut(2)
    real = param_module.tutte_embedding
    monkeypatch.setattr(param_module, "tutte_embedding", lambda *a, **kw: real(*a, **kw) * np.array([-1.0, 1.0]))
    with pytest.raises(ParameterisationError, match="Tutte"):
        parameterise(cut)


def tube(n_around, length, radius=0.5):
    """Closed tube with near-equilateral triangles (rings one edge apart) and point caps."""
    n_rings = int(length / (2 * np.pi * radius / n_around)) + 1
    theta = 2 * np.pi * np.arange(n_around) / n_around
    rings = []
    for k in range(n_rings):
        t = theta + (k % 2) * np.pi / n_around  # stagger alternate rings: near-equilateral triangles
        rings.append(np.stack([radius * np.cos(t), radius * np.sin(t), np.full(n_around, length * k / (n_rings - 1))], 1))
    V = np.concatenate(rings + [[[0, 0, -radius]], [[0, 0, length + radius]]])
    F = []
    for k in range(n_rings - 1):
        for i in range(n_around):
            a, b = k * n_around + i, k * n_around + (i + 1) % n_around
            c, d = a + n_around, b + n_around
            F += [[a, b, c], [b, d, c]] if k % 2 == 0 else [[a, b, d], [a, d, c]]
    bottom, top, last = len(V) - 2, len(V) - 1, (n_rings - 1) * n_around
    for i in range(n_around):
        F += [[bottom, (i + 1) % n_around, i], [top, last + i, last + (i + 1) % n_around]]
    return V, np.asarray(F, dtype=np.int64), [top, last, last + n_around // 2]


def test_long_protrusion_crushed_below_precision_is_recovered_by_reweighting():
    """All cones at one end of a 120:1 tube: uniform Tutte shrinks the far end exponentially, below
    double precision (areas ~1e-63 and flipped by rounding), and is refused; the stretch-reweighted
    Tutte start (the default) recovers it and SLIM finishes without a flip."""
    V, F, cones = tube(12, 60.0)
    assert mesh_report(V, F)["genus"] == 0 and signed_volume(V, F) > 0
    cut = cut_to_square(V, F, cones, 0)
    with pytest.raises(ParameterisationError, match="crushes"):
        parameterise(cut, tutte_reweight_iterations=0)
    check_param(cut, parameterise(cut))
    # a shorter tube (10:1) still works: the crushing stays representable and SLIM unfolds it
    V, F, cones = tube(12, 5.0)
    cut = cut_to_square(V, F, cones, 0)
    check_param(cut, parameterise(cut))


def _vertex_nearest(V, p):
    return int(np.argmin(np.linalg.norm(V - np.asarray(p, float), axis=1)))


def test_guided_cut_takes_the_long_way_round_through_its_guide():
    s = trimesh.creation.icosphere(subdivisions=3)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    centre, cone0, cone1 = (_vertex_nearest(V, p) for p in ((1, 0, 0), (0, 1, 0), (0, -1, 0)))
    cones = np.array([cone0, centre, cone1])
    plain = cut_to_square(V, F, cones, 1)
    # the shortest path centre -> cone0 follows the equator's quarter (z = 0) up to the mesh's zig-zag
    assert np.abs(V[plain.path0, 2]).max() < 0.35
    # guide points on the great circle over the north pole: twice as long, but 20x cheaper near the guide
    t = np.linspace(0, np.pi, 200)
    over_pole = np.concatenate([np.stack([np.cos(t[:100]), 0 * t[:100], np.sin(t[:100])], 1),
                                np.stack([0 * t[100:], -np.cos(t[100:]), np.sin(t[100:])], 1)])
    guide = CutGuide(points0=over_pole, points1=np.zeros((0, 3)), radius=0.15)
    guided = cut_to_square(V, F, cones, 1, guide)
    check_cut(V, F, guided)
    assert V[guided.path0, 2].max() > 0.95  # through the pole
    assert np.linalg.norm(np.diff(V[guided.path0], axis=0), axis=1).sum() > 0.9 * np.pi
    # path1 has no guide points: it stays the plain shortest path
    np.testing.assert_array_equal(guided.path1, plain.path1)


def test_matched_cut_guide_carries_a_cut_onto_a_deformed_copy():
    # B is A with a bulge along A's first cut path (a meridian), so B's own shortest path takes another
    # meridian; the matches are exact (the same surface points on both). The guide must lead B's cut
    # back along A's. A few stray matches (fewer than `neighbours`) must not pull it anywhere.
    s = trimesh.creation.icosphere(subdivisions=3)
    VA, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    cones = np.array([_vertex_nearest(VA, (0, 0, -1)), _vertex_nearest(VA, (0, 0, 1)), _vertex_nearest(VA, (1, 0, 0))])
    a = cut_to_square(VA, F, cones, 1)
    azimuth = np.arctan2(VA[:, 1], VA[:, 0])
    phi0 = np.angle(np.exp(1j * azimuth[a.path0[1:-1]]).mean())
    bulge = 1 + 0.4 * np.exp(-np.angle(np.exp(1j * (azimuth - phi0))) ** 2 / 0.1) * (1 - VA[:, 2] ** 2)
    VB = VA * bulge[:, None]
    plain = cut_to_square(VB, F, cones, 1)
    assert len(np.intersect1d(plain.path0, a.path0)) <= 2  # only the cones: another meridian
    rng = np.random.default_rng(0)
    face = rng.integers(0, len(F), 20000)
    bary = rng.dirichlet(np.ones(3), 20000)
    stray = np.flatnonzero(np.abs(np.angle(np.exp(1j * (azimuth - phi0)))) > 2.5)[:3]

    def at_vertices(vertices):  # a face of each vertex, with the one-hot barycentric of that corner
        face_of = np.argmax((F[None] == np.asarray(vertices)[:, None, None]).any(2), axis=1)
        return face_of, (F[face_of] == np.asarray(vertices)[:, None]).astype(float)

    stray_src, stray_tgt = at_vertices([a.path0[len(a.path0) // 2]] * 3), at_vertices(stray)
    matches = {"src_face": np.concatenate([face, stray_src[0]]), "src_bary": np.concatenate([bary, stray_src[1]]),
               "tgt_face": np.concatenate([face, stray_tgt[0]]), "tgt_bary": np.concatenate([bary, stray_tgt[1]])}
    guide = matched_cut_guide(VA, F, cones, 1, matches, VB, F, select_radius=0.02, tube_radius=0.05)
    assert 0 < len(guide.points0) < len(face) // 10 and 0 < len(guide.points1) < len(face) // 10
    b = cut_to_square(VB, F, cones, 1, guide)
    check_cut(VB, F, b)
    np.testing.assert_array_equal(b.path0, a.path0)


def test_a_guided_cut_that_cannot_be_laid_out_falls_back_to_shortest_paths(monkeypatch):
    import nssm.param.square as square_module
    from nssm.param.square import guided_square_layout

    s = trimesh.creation.icosphere(subdivisions=2)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    cones = np.array([_vertex_nearest(V, (0, 1, 0)), _vertex_nearest(V, (1, 0, 0)), _vertex_nearest(V, (0, -1, 0))])
    slim = {"slim_max_iterations": 20, "slim_rel_tol": 3e-3, "slim_soft_p": 1e8, "tutte_reweight_iterations": 2}
    plain, _, _, how = guided_square_layout(V, F, cones, 1, None, slim)
    assert how == "shortest"
    real = square_module.square_layout

    def refuse_guided(*args, guide=None, **kwargs):
        if guide is not None:
            raise ParameterisationError("a limb crushed below precision")
        return real(*args, **kwargs)

    monkeypatch.setattr(square_module, "square_layout", refuse_guided)
    guide = CutGuide(points0=V[:5], points1=V[:5], radius=0.1)
    arrays, _, _, how = guided_square_layout(V, F, cones, 1, guide, slim)
    assert how.startswith("shortest (guided cut failed: a limb crushed")
    np.testing.assert_array_equal(arrays["uv"], plain["uv"])


def test_cut_slim_b_with_the_matches_guide_names_its_missing_inputs(tmp_path):
    from nssm.cli import Context
    from nssm.config import section_defaults
    from nssm.stages import cut_slim

    params = {**section_defaults("cut_slim"), "guide_b": "matches"}
    with pytest.raises(CutError, match="--intake-a and --matches"):
        cut_slim.run({"intake": tmp_path / "b.h5", "cones": tmp_path / "c.h5"}, tmp_path / "out.h5", params,
                     Context(options={"side": "B"}))


def test_without_chords_cuts_out_the_loops_a_path_closes_with_one_edge():
    from nssm.param.cut import _edge_graph, without_chords

    s = trimesh.creation.icosphere(subdivisions=2)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    graph = _edge_graph(V, F)
    u, v, w = F[0]
    # round two sides of a triangle: the third side is a chord
    np.testing.assert_array_equal(without_chords(np.array([u, v, w]), graph), [u, w])
    # a shortest path has no chords and stays as it is
    path = cut_to_square(V, F, np.array([_vertex_nearest(V, p) for p in ((0, 1, 0), (1, 0, 0), (0, -1, 0))]), 1).path0
    np.testing.assert_array_equal(without_chords(path, graph), path)
    # a detour that comes back beside where it left is cut short, and what is left is an edge path
    detour = np.concatenate([path[:2], [x for x in graph.indices[graph.indptr[path[1]]:graph.indptr[path[1] + 1]]
                                        if x not in path][:1], path[1:]])
    tight = without_chords(detour, graph)
    assert len(tight) < len(detour)
    assert all(graph[int(a), int(b)] > 0 for a, b in zip(tight[:-1], tight[1:]))
