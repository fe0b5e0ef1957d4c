"""PL surface, seamless warp, map network, losses, distillation loop and map extraction."""

import dataclasses
import math

import numpy as np
import pytest
import torch
import trimesh

from nssm.param.cut import rotate_about, cut_to_square
from nssm.maps.distill import (
    CORNERS,
    CutSide,
    DistillError,
    DistillNaNError,
    DistillParams,
    MapNet,
    MapNetConfig,
    Matches,
    cone_loss,
    distill,
    extract_maps,
    fold_loss,
    map_jacobian,
    orbifold_images,
    sample_boundary_twins,
    seam_loss,
    seamless_warp,
    smooth_loss,
    warp_region,
)
from nssm.param.slim import parameterise
from nssm.geometry.surface import PLSurface, TriangleLocator

SMALL = DistillParams(
    iterations=40, n_matches=64, n_domain=128, n_boundary=32, outlier_every=0, checkpoint_every=0
)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def sphere():
    s = trimesh.creation.icosphere(subdivisions=2)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    cones = np.argmax(V @ np.eye(3).T, axis=0)
    cut = cut_to_square(V, F, cones, 1)
    side = CutSide.from_cut(cut, parameterise(cut))
    return V, F, cut, side


def random_matches(side, k, seed=0):
    rng = np.random.default_rng(seed)
    f = rng.integers(0, len(side.faces), k)
    b = rng.dirichlet([1.0, 1.0, 1.0], k)
    return f, b


# ----------------------------------------------------------------------------- surface


def test_pl_surface_reproduces_vertices_and_is_affine(sphere):
    _, _, _, side = sphere
    surf = PLSurface(side.uv, side.faces, side.xyz)
    assert np.abs(surf.evaluate(side.uv) - side.xyz).max() < 1e-12
    f, b = random_matches(side, 50)
    q = np.einsum("kj,kjd->kd", b, side.uv[side.faces[f]])
    face, bary = surf.locate(q)
    assert np.array_equal(face, f) and np.abs(bary - b).max() < 1e-9
    qt = torch.tensor(q, requires_grad=True)
    out = surf(qt)
    assert torch.allclose(out, torch.tensor(np.einsum("kj,kjd->kd", b, side.xyz[side.faces[f]])), atol=1e-12)
    for i in range(3):
        (g,) = torch.autograd.grad(out[:, i].sum(), qt, retain_graph=True)
        assert np.allclose(g.numpy(), surf.jacobian[f, i, :], atol=1e-12)
    # outside the square: clamped onto the boundary
    outside = torch.tensor([[1.3, 0.2], [-0.4, -1.0 - 1e-7], [5.0, 5.0]], dtype=torch.float64)
    assert torch.allclose(surf(outside), surf(outside.clamp(-1, 1)))


def test_locator_handles_flipped_and_overlapping_triangles():
    uv = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=np.float64)
    F = np.array([[0, 1, 2], [1, 3, 2], [0, 2, 1]])  # face 2 is face 0 flipped (overlap)
    loc = TriangleLocator(uv, F)
    face, bary, score = loc.locate(np.array([[0.2, 0.2], [0.8, 0.8], [2.0, 2.0]]))
    assert face[:2].tolist() == [0, 1]  # the first containing triangle wins
    assert score[2] < 0  # a miss is flagged
    assert loc.hit_counts(np.array([[0.2, 0.2], [0.8, 0.8]])).tolist() == [2, 1]
    assert np.allclose(np.einsum("kj,kjd->kd", bary[:2], uv[F[face[:2]]]), [[0.2, 0.2], [0.8, 0.8]])


def test_locator_picks_the_lowest_containing_face_else_the_most_inside_candidate():
    rng = np.random.default_rng(3)
    uv = rng.uniform(-1, 1, (60, 2))
    F = rng.integers(0, 60, (200, 3))  # a soup: overlapping, flipped and degenerate triangles
    F[::17, 2] = F[::17, 1]
    loc = TriangleLocator(uv, F)
    q = rng.uniform(-1.2, 1.2, (3000, 2))
    face, bary, score = loc.locate(q)
    tri = uv[F]
    with np.errstate(divide="ignore", invalid="ignore"):  # every query against every face
        e1, e2, d = (tri[:, 1] - tri[:, 0])[None], (tri[:, 2] - tri[:, 0])[None], q[:, None] - tri[None, :, 0]
        den = e1[..., 0] * e2[..., 1] - e2[..., 0] * e1[..., 1]
        l1 = (d[..., 0] * e2[..., 1] - e2[..., 0] * d[..., 1]) / den
        l2 = (e1[..., 0] * d[..., 1] - d[..., 0] * e1[..., 1]) / den
        all_min = np.nan_to_num(np.minimum(np.minimum(1 - l1 - l2, l1), l2), nan=-np.inf)
    inside = all_min >= 1e-7  # clearly inside: no candidate-grid or tolerance question
    clear = inside.any(axis=1)
    assert 0.3 < clear.mean() < 1.0  # both kinds of queries occur
    assert np.array_equal(face[clear], inside[clear].argmax(axis=1))
    assert np.allclose(np.einsum("kj,kjd->kd", bary[clear], tri[face[clear]]), q[clear])
    # the rest: the candidate (a face whose box covers the query's grid cell) of largest smallest barycentric
    qi, cf, cb = loc.candidates(q)
    cs = np.nan_to_num(cb.min(axis=1), nan=-np.inf)
    for i in np.flatnonzero(~clear)[:300]:
        mine = qi == i
        if not mine.any():
            assert face[i] == -1
            continue
        c_in = mine & (cs >= -1e-9)
        want = cf[c_in].min() if c_in.any() else cf[mine][np.argmax(cs[mine])]
        assert face[i] == want and score[i] == cs[(qi == i) & (cf == want)][0]


# ----------------------------------------------------------------------------- warp


def test_seamless_warp_brings_every_region_inside():
    g = torch.linspace(-2.5, 2.5, 101, dtype=torch.float64)
    x = torch.cartesian_prod(g, g)
    assert set(warp_region(x).tolist()) == set(range(9))  # all eight outside regions and inside
    y = seamless_warp(x)
    assert (y.abs() <= 1 + 1e-12).all()
    inside = (x.abs() <= 1).all(dim=1)
    assert torch.equal(y[inside], x[inside])
    # the corners' own regions: 180 degrees about a, b, c, b'
    e = 0.1
    for (cx, cy) in CORNERS:
        p = torch.tensor([[cx * (1 + e), cy * (1 + e)]], dtype=torch.float64)
        assert torch.allclose(seamless_warp(p), torch.tensor([[cx * (1 - e), cy * (1 - e)]], dtype=torch.float64))


def test_seamless_warp_agrees_with_twins(sphere):
    _, _, cut, side = sphere
    p, q = side.uv[cut.twins[:, 0]], side.uv[cut.twins[:, 1]]  # p on top/bottom, q on left/right
    assert np.abs(rotate_about(p, cut.twin_pivot, cut.twin_angle) - q).max() < 1e-9
    eps = 1e-4
    out_p = p + eps * np.stack([np.zeros(len(p)), np.sign(p[:, 1])], 1)  # beyond top / bottom
    out_q = q + eps * np.stack([np.sign(q[:, 0]), np.zeros(len(q))], 1)  # beyond left / right
    edge = (np.abs(p[:, 0]) < 1 - 2 * eps)  # away from the corners
    wp = seamless_warp(torch.tensor(out_p[edge])).numpy()
    wq = seamless_warp(torch.tensor(out_q[edge])).numpy()
    # exactly the twin rotation, and within eps of the twin copy
    assert np.abs(wp - rotate_about(out_p[edge], cut.twin_pivot[edge], cut.twin_angle[edge])).max() < 1e-12
    assert np.abs(wp - q[edge]).max() < 1.01 * eps and np.abs(wq - p[edge]).max() < 1.01 * eps
    # the ring of images of a point covers each outside region once
    img = orbifold_images(np.array([[0.9, 0.95]]))
    assert sorted(warp_region(torch.tensor(img[:, 0])).tolist()) == list(range(9))
    assert np.allclose(seamless_warp(torch.tensor(img[:, 0])).numpy(), [[0.9, 0.95]] * 9)


# ----------------------------------------------------------------------------- model, losses


def test_mapnet_starts_as_identity():
    torch.manual_seed(0)
    h = MapNet()
    assert sum(p.numel() for p in h.parameters()) == 132_738
    x = torch.rand(64, 2) * 2 - 1
    assert torch.equal(h(x), x)
    assert torch.allclose(map_jacobian(h, x), torch.eye(2).expand(64, 2, 2))
    with pytest.raises(dataclasses.FrozenInstanceError):
        h.config.width = 3


@pytest.mark.parametrize("octaves", [0, 4])
def test_analytic_jacobian_matches_autodiff(octaves):
    torch.manual_seed(1)
    h = MapNet(MapNetConfig(fourier_octaves=octaves))
    for p in h.parameters():
        torch.nn.init.normal_(p, std=0.05)
    x = torch.rand(32, 2) * 2 - 1
    J = map_jacobian(h, x, "analytic")
    assert torch.allclose(J, map_jacobian(h, x, "jacrev"), atol=1e-5)
    assert torch.allclose(J, map_jacobian(h, x, "fd"), atol=5e-3 * (1 + 2 ** octaves))


def test_fourier_mapnet_starts_as_identity_and_sees_its_octaves():
    h = MapNet(MapNetConfig(fourier_octaves=3))
    x = torch.rand(16, 2) * 2 - 1
    assert torch.equal(h(x), x) and h.inp.in_features == 2 + 4 * 3
    enc = h.encode(x)
    assert torch.allclose(enc[:, 2 + 2], torch.sin(4 * math.pi * x[:, 0]))  # u's third octave
    assert torch.allclose(enc[:, 2 + 6 + 3], torch.cos(math.pi * x[:, 1]))  # v's first octave (cos)


def test_losses():
    det = torch.tensor([2.0, 0.5, -0.5, -1.0])
    assert fold_loss(det[:2]) == 0
    assert torch.isclose(fold_loss(det), (math.exp(0.5) + math.exp(1.0)) / 4 * torch.ones(()))
    c = torch.tensor(CORNERS)
    assert cone_loss(c, c) == 0 and torch.isclose(cone_loss(c + 0.1, c), torch.tensor(0.02))
    gen = torch.Generator().manual_seed(0)
    p, q, piv, ang = sample_boundary_twins(16, gen, torch.float64)
    one = torch.ones(8, dtype=torch.float64)
    assert torch.equal(p[:8, 1], one) and torch.allclose(q[:8, 0], -one)  # top -> left (about a)
    assert torch.equal(p[8:, 1], -one) and torch.allclose(q[8:, 0], one)  # bottom -> right (about c)
    assert seam_loss(q, p, piv, ang) < 1e-28  # the identity is seamless
    assert seam_loss(q + 0.1, p, piv, ang) > 0
    J = torch.randn(8, 2, 2)
    assert smooth_loss(J, J) == 0 and torch.isclose(smooth_loss(J, J + 1), torch.tensor(4.0))


# ----------------------------------------------------------------------------- distillation


def test_identity_pair_stays_identity_and_extracts_identity(sphere):
    V, _, _, side = sphere
    f, b = random_matches(side, 400)
    torch.manual_seed(0)
    maps = extract_maps(MapNet(), side, side, len(V), len(V))  # the exact identity
    for k in ("n_flipped", "n_overlap", "n_unlocated", "n_warped"):
        assert maps[k] == 0, k
    first = np.arange(len(V))  # cut vertex v < n is a copy of closed vertex v
    for face, bary in ((maps["map_ab_face"], maps["map_ab_bary"]), (maps["map_ba_face"], maps["map_ba_bary"])):
        pos = np.einsum("kj,kjd->kd", bary, side.xyz[side.faces[face]])
        assert np.abs(pos - side.xyz[first]).max() < 1e-5

    res = distill(side, side, Matches(f, b, f, b), dataclasses.replace(SMALL, lr=1e-4), seed=0, progress=False)
    assert res.completed and res.iterations == SMALL.iterations
    assert set(res.losses) == {"matches", "fold", "cones", "seamless", "smooth", "total"}
    x = torch.rand(500, 2) * 2 - 1
    with torch.no_grad():
        assert (res.model(x) - x).abs().max() < 0.03
    maps = extract_maps(res.model, side, side, len(V), len(V))
    assert maps["n_flipped"] == 0
    pos = np.einsum("kj,kjd->kd", maps["map_ab_bary"], side.xyz[side.faces[maps["map_ab_face"]]])
    assert np.linalg.norm(pos - side.xyz[first], axis=1).max() < 0.1  # the sphere's diameter is ~1.1


def test_match_loss_decreases_on_a_known_warp(sphere):
    _, _, _, side = sphere
    surf = PLSurface(side.uv, side.faces, side.xyz)
    f, b = random_matches(side, 500, seed=3)
    p = np.einsum("kj,kjd->kd", b, side.uv[side.faces[f]])
    # a smooth swirl of the square that fixes its boundary: rotation by up to ~10 degrees
    r = 0.18 * np.sin(np.pi * (p[:, 0] + 1) / 2) * np.sin(np.pi * (p[:, 1] + 1) / 2)
    c, s = np.cos(r), np.sin(r)
    w = np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], 1)
    tf, tb = surf.locate(w)
    # the match term alone (cone/seam penalties off: at the paper's weights they dominate the
    # first thousands of iterations), every match in every batch, so the signal is not noise
    params = dataclasses.replace(SMALL, iterations=150, lr=1e-4, n_matches=500, weight_cones=0.0, weight_seamless=0.0)
    res = distill(side, side, Matches(f, b, tf, tb), params, seed=1, progress=False)
    m = res.losses["matches"]
    assert m[-10:].mean() < 0.8 * m[0]  # m[0] is the identity's loss (h starts as identity)
    with torch.no_grad():
        hp = res.model(torch.tensor(p, dtype=torch.float32)).numpy()
    assert np.abs(hp - w).mean() < 0.9 * np.abs(p - w).mean()  # h moved towards the warp


def test_checkpoint_resume_is_deterministic(sphere, tmp_path):
    _, _, _, side = sphere
    f, b = random_matches(side, 300, seed=5)
    g, c = random_matches(side, 300, seed=6)  # noisy targets, so outlier dropping matters
    m = Matches(f, b, g, c)
    params = dataclasses.replace(SMALL, iterations=8, outlier_every=3, checkpoint_every=2)
    straight = distill(side, side, m, params, seed=7, progress=False)
    ck = tmp_path / "h.pt"
    half = distill(side, side, m, params, seed=7, checkpoint_path=ck, progress=False, stop_at=5)
    assert not half.completed and half.iterations == 5 and ck.exists()
    resumed = distill(side, side, m, params, seed=7, checkpoint_path=ck, progress=False)
    assert resumed.completed and resumed.iterations == 8
    for (k, v1), v2 in zip(straight.model.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(v1, v2), k
    assert np.array_equal(straight.remaining, resumed.remaining) and (~straight.remaining).sum() == 60 + 48
    for k in straight.losses:
        assert np.array_equal(straight.losses[k], resumed.losses[k]), k
    with pytest.raises(DistillError, match="different run"):
        distill(side, side, m, params, seed=8, checkpoint_path=ck, progress=False)
    # a checkpoint written before a setting existed is taken when the setting is at its default
    old = torch.load(ck, weights_only=True)
    del old["params"]["constraint_growth"]
    torch.save(old, ck)
    assert distill(side, side, m, params, seed=7, checkpoint_path=ck, progress=False).completed
    torch.save(old, ck)
    with pytest.raises(DistillError, match="different run"):
        distill(side, side, m, dataclasses.replace(params, constraint_growth=2.0), seed=7, checkpoint_path=ck,
                progress=False)


def test_a_planted_checkpoint_is_refused_without_running(sphere, tmp_path):
    from test_checkpoint import plant

    _, _, _, side = sphere
    f, b = random_matches(side, 100, seed=5)
    marker = tmp_path / "marker"
    with pytest.raises(DistillError, match=r"h\.pt: refused as a checkpoint"):
        distill(side, side, Matches(f, b, f, b), SMALL, seed=7, checkpoint_path=plant(tmp_path / "h.pt", marker),
                progress=False)
    assert not marker.exists()


def test_nan_is_reported_with_iteration_and_term(sphere):
    _, _, _, side = sphere
    f, b = random_matches(side, 200, seed=2)
    bad = b.copy()
    bad[::2] = np.nan
    with pytest.raises(DistillNaNError, match="'matches' is nan at iteration 0") as err:
        distill(side, side, Matches(f, b, f, bad), SMALL, seed=0, progress=False)
    assert err.value.term == "matches" and err.value.iteration == 0


def test_bad_matches_are_refused(sphere):
    _, _, _, side = sphere
    f, b = random_matches(side, 10)
    with pytest.raises(DistillError, match="tgt_face out of range"):
        distill(side, side, Matches(f, b, f + len(side.faces), b), SMALL, progress=False)
    with pytest.raises(DistillError, match="same non-zero number"):
        distill(side, side, Matches(f, b, f[:5], b[:5]), SMALL, progress=False)


def test_learning_rate_schedule():
    from nssm.maps.distill import _cosine_lr

    p = DistillParams(iterations=100, lr=1e-3)
    assert _cosine_lr(p, 0) == pytest.approx(1e-3) and _cosine_lr(p, 50) == pytest.approx(5e-4)
    assert _cosine_lr(p, 100) == pytest.approx(0.0, abs=1e-15)
    w = dataclasses.replace(p, warmup=10)
    assert _cosine_lr(w, 0) == pytest.approx(1e-4, rel=1e-2) and _cosine_lr(w, 60) == _cosine_lr(p, 60)


def test_cone_and_seam_weights_grow_to_their_full_values(sphere):
    from nssm.maps.distill import _constraint_scale

    p = DistillParams(iterations=11, constraint_growth=100.0)
    assert [_constraint_scale(p, i) for i in (0, 5, 10)] == pytest.approx([0.01, 0.1, 1.0])
    assert _constraint_scale(dataclasses.replace(p, constraint_growth=1.0), 3) == 1.0
    # the loop weighs the recorded terms so: the total of every iteration is rebuilt from them
    _, _, _, side = sphere
    f, b = random_matches(side, 200, seed=4)
    g, c = random_matches(side, 200, seed=9)
    params = dataclasses.replace(SMALL, iterations=6, constraint_growth=1000.0)
    L = distill(side, side, Matches(f, b, g, c), params, seed=0, progress=False).losses
    scale = np.array([_constraint_scale(params, i) for i in range(6)])
    rebuilt = (params.weight_matches * L["matches"] + params.weight_fold * L["fold"] + params.weight_smooth * L["smooth"]
               + scale * (params.weight_cones * L["cones"] + params.weight_seamless * L["seamless"]))
    assert scale[0] == pytest.approx(1e-3) and L["seamless"].max() > 0
    np.testing.assert_allclose(L["total"], rebuilt, rtol=1e-4)


class _Rotation(torch.nn.Module):
    """``h = g``, a rotation of the orbifold's group: the surface map it induces is the identity."""

    def __init__(self, pivot, angle):
        super().__init__()
        self.dummy = torch.nn.Parameter(torch.zeros((), dtype=torch.float64))
        self.pivot, self.angle = torch.tensor(pivot, dtype=torch.float64), angle

    def forward(self, x):
        c, s = math.cos(self.angle), math.sin(self.angle)
        d = x - self.pivot
        return self.pivot + torch.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], 1)


@pytest.mark.parametrize("region", range(1, 9))
def test_extract_maps_across_the_seams(sphere, region):
    """h sends the whole square into one outside region: A->B needs the warp, B->A the images."""
    from nssm.maps.distill import REGIONS

    V, _, _, side = sphere
    _, pivot, angle = REGIONS[region]
    maps = extract_maps(_Rotation(pivot, -angle), side, side, len(V), len(V))
    assert maps["n_warped"] > len(V) // 2 and maps["n_flipped"] == 0 and maps["n_unlocated"] == 0
    for face, bary in ((maps["map_ab_face"], maps["map_ab_bary"]), (maps["map_ba_face"], maps["map_ba_bary"])):
        pos = np.einsum("kj,kjd->kd", bary, side.xyz[side.faces[face]])
        assert np.abs(pos - side.xyz[: len(V)]).max() < 1e-6


def test_a_point_no_mapped_triangle_comes_near_gets_the_nearest_one():
    """B -> A's last resort (on SHREC'19 1 -> 29 one B vertex had no candidate triangle for any of its 9 images,
    and its face id -1 stopped evaluate and refine-map): the mapped triangle nearest any image, with the
    image's barycentric coordinates in it."""
    from nssm.maps.distill import _nearest_triangle

    z = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0], [6.0, 5.0], [5.0, 6.0]])
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    images = np.full((9, 2, 2), 100.0)  # every image far away but one per point
    images[4, 0] = [0.25, 0.25]  # inside triangle 0
    images[7, 1] = [5.0, 4.0]  # below triangle 1
    face, bary = _nearest_triangle(z, faces, images)
    assert face.tolist() == [0, 1]
    assert np.allclose(bary[0], [0.5, 0.25, 0.25])
    assert np.allclose(bary[1], [2.0, 0.0, -1.0])  # outside: extract_maps clips it onto the triangle


class _Fold(torch.nn.Module):
    """The identity with a narrow bump pushing along x: where its slope passes -1, the map folds over."""

    def __init__(self, centre, amplitude=0.5, width=0.2):
        super().__init__()
        self.dummy = torch.nn.Parameter(torch.zeros((), dtype=torch.float64))
        self.centre, self.amplitude, self.width = torch.tensor(centre, dtype=torch.float64), amplitude, width

    def forward(self, x):
        bump = torch.exp(-((x - self.centre) ** 2).sum(1) / self.width ** 2)
        return x + self.amplitude * bump[:, None] * torch.tensor([1.0, 0.0], dtype=torch.float64)


def test_extract_maps_untangles_a_fold_and_keeps_the_rest(sphere):
    V, _, _, side = sphere
    interior = side.uv[: len(V)][np.abs(side.uv[: len(V)]).max(axis=1) < 0.6]
    centre = interior[np.argmin(np.linalg.norm(interior - [0.2, -0.1], axis=1))] + [0.05, 0.02]
    h = _Fold(centre)
    raw = extract_maps(h, side, side, len(V), len(V))
    assert raw["n_flipped"] > 0 and raw["untangle"] is None
    fixed = extract_maps(h, side, side, len(V), len(V), untangle_folds=True)
    assert fixed["n_flipped"] == 0 and fixed["untangle"].flipped_before == raw["n_flipped"]
    assert fixed["n_overlap"] <= raw["n_overlap"]
    moved = np.any(fixed["mapped_uv_a"] != raw["mapped_uv_a"], axis=1)
    assert 0 < moved.sum() == fixed["untangle"].moved
    # what was not moved is mapped exactly as before
    first = np.arange(len(V))
    keep = ~moved[first]
    assert np.array_equal(fixed["map_ab_face"][keep], raw["map_ab_face"][keep])
