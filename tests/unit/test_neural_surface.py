"""Neural surfaces f: square -> surface (overfit-fA/fB) and distillation against them."""

import dataclasses

import numpy as np
import pytest
import torch
import trimesh

from nssm.param.cut import cut_to_square
from nssm.maps.distill import CutSide, DistillParams, distill, surface_map_jacobian, MapNet
from nssm.maps.neural_surface import (
    FrozenSurface,
    NeuralSurface,
    NeuralSurfaceConfig,
    NeuralSurfaceError,
    OverfitParams,
    SurfaceSamples,
    fidelity_report,
    load_surface,
    overfit,
)
from nssm.param.slim import parameterise

SMALL = NeuralSurfaceConfig(hidden=48, blocks=2, fourier_octaves=3)  # plain MLP with Fourier features
GRID = NeuralSurfaceConfig(hidden=32, blocks=1, grid_levels=3, grid_base=8, grid_max=32)  # the default's kind
FAST = OverfitParams(iterations=400, batch=512, lr=1e-2, check_every=100, early_stop_error=0.0, checkpoint_every=50)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def sphere_side():
    s = trimesh.creation.icosphere(subdivisions=2)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    V *= np.sqrt(4.0 / s.area)  # cut-slim's convention: area 4
    cut = cut_to_square(V, F, np.argmax(V @ np.eye(3).T, axis=0), 1)
    return CutSide.from_cut(cut, parameterise(cut))


@pytest.fixture(scope="module")
def fitted(sphere_side):
    samples = SurfaceSamples(sphere_side.uv, sphere_side.faces, sphere_side.xyz)
    return samples, overfit(samples, GRID, FAST, seed=0, progress=False)


def test_samples_are_exact_points_of_the_surface(sphere_side):
    samples = SurfaceSamples(sphere_side.uv, sphere_side.faces, sphere_side.xyz)
    uv, xyz, nrm = samples.draw(2000, np.random.default_rng(0))
    assert uv.shape == (2000, 2) and np.abs(uv).max() <= 1 + 1e-12
    np.testing.assert_allclose(samples.pl.evaluate(uv), xyz, atol=1e-9)  # the PL image of its uv
    # an icosphere: every surface point lies inside the vertices' sphere, and close to it
    radius = np.linalg.norm(sphere_side.xyz, axis=1).max()
    r = np.linalg.norm(xyz, axis=1)
    assert np.all(r <= radius + 1e-9) and r.mean() > 0.97 * radius
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0)
    assert np.mean((nrm * xyz).sum(1) > 0) == 1.0  # outward face normals


def test_overfit_learns_the_sphere(fitted):
    samples, result = fitted
    assert result.iterations == FAST.iterations and not result.stopped_early
    assert result.losses["position"][-20:].mean() < 0.05 * result.losses["position"][:20].mean()
    rep = fidelity_report(result.model, samples, n=4000)
    # a small grid + net after 400 iterations: within a few percent of sqrt(area), and
    # closer to the surface than to the exact PL image of its uv (it may slide along the surface)
    assert rep["position_mean"] < 0.05 and rep["surface_mean"] < rep["position_mean"] + 1e-9
    assert rep["normal_median_deg"] < 15.0
    assert rep["seam_mean"] < 0.05
    checks = result.losses["check_error"]
    assert len(checks) == 4 and checks[-1] < 0.5 * checks[0]


def test_early_stop_on_fidelity(sphere_side):
    samples = SurfaceSamples(sphere_side.uv, sphere_side.faces, sphere_side.xyz)
    params = dataclasses.replace(FAST, early_stop_error=0.2, check_every=20)
    result = overfit(samples, SMALL, params, seed=0, progress=False)
    assert result.stopped_early and result.iterations < FAST.iterations
    assert result.iterations % 20 == 0 and result.losses["check_error"][-1] <= 0.2


def test_overfit_resumes_to_the_same_weights(sphere_side, tmp_path):
    samples = SurfaceSamples(sphere_side.uv, sphere_side.faces, sphere_side.xyz)
    params = dataclasses.replace(FAST, iterations=120, check_every=40)
    straight = overfit(samples, SMALL, params, seed=3, progress=False)
    ck = tmp_path / "f.ckpt"
    first = overfit(samples, SMALL, params, seed=3, checkpoint_path=ck, progress=False, stop_at=50)
    assert first.iterations == 50 and ck.exists()
    resumed = overfit(samples, SMALL, params, seed=3, checkpoint_path=ck, progress=False)
    assert resumed.iterations == 120
    for a, b in zip(straight.model.parameters(), resumed.model.parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    np.testing.assert_array_equal(straight.losses["total"], resumed.losses["total"])
    with pytest.raises(NeuralSurfaceError, match="different run"):
        overfit(samples, SMALL, params, seed=4, checkpoint_path=ck, progress=False)


def test_overfit_refuses_a_planted_checkpoint_without_running_it(sphere_side, tmp_path):
    from test_checkpoint import plant

    samples = SurfaceSamples(sphere_side.uv, sphere_side.faces, sphere_side.xyz)
    marker = tmp_path / "marker"
    with pytest.raises(NeuralSurfaceError, match=r"f\.ckpt: refused as a checkpoint"):
        overfit(samples, SMALL, FAST, seed=3, checkpoint_path=plant(tmp_path / "f.ckpt", marker), progress=False)
    assert not marker.exists()


def test_weights_round_trip_and_size_check(fitted):
    _, result = fitted
    flat = torch.nn.utils.parameters_to_vector(result.model.parameters()).detach().numpy()
    rebuilt = load_surface(flat, dataclasses.asdict(GRID))
    uv = torch.rand(50, 2) * 2 - 1
    torch.testing.assert_close(rebuilt(uv), result.model(uv))
    with pytest.raises(NeuralSurfaceError, match="weights"):
        load_surface(flat[:-1], dataclasses.asdict(GRID))


def test_jacobian_matches_autograd():
    torch.manual_seed(0)
    model = NeuralSurface(SMALL)
    uv = (torch.rand(16, 2) * 1.6 - 0.8).double()
    model = model.double()
    J = model.jacobian(uv, step=1e-5)
    exact = torch.func.vmap(torch.func.jacrev(model))(uv)
    torch.testing.assert_close(J, exact, rtol=1e-5, atol=1e-6)


def test_identity_map_jacobian_between_identical_surfaces_is_a_tangent_projection(fitted):
    """h = identity and f_A = f_B: the surface map is the identity on the tangent plane."""
    _, result = fitted
    f = FrozenSurface(result.model)
    x = torch.rand(64, 2) * 1.2 - 0.6
    J = surface_map_jacobian(MapNet(), f, f, x)  # MapNet starts as the identity
    Ja = f.jacobian(x)
    # J maps A's tangent vectors to themselves
    torch.testing.assert_close(J @ Ja, Ja, rtol=1e-2, atol=1e-2)


def test_distill_against_neural_surfaces_runs_and_resumes(fitted, sphere_side, tmp_path):
    """surface: neural: identity matches on the same sphere keep h near the identity."""
    _, result = fitted
    f = FrozenSurface(result.model)
    rng = np.random.default_rng(0)
    k = 200
    face = rng.integers(0, len(sphere_side.faces), k)
    bary = rng.dirichlet(np.ones(3), k)
    matches = {"src_face": face, "src_bary": bary, "tgt_face": face, "tgt_bary": bary}
    params = DistillParams(iterations=30, n_matches=64, n_domain=64, n_boundary=32, outlier_every=0,
                           checkpoint_every=10, warmup=5)
    straight = distill(sphere_side, sphere_side, matches, params, seed=0, progress=False, surfaces=(f, f))
    assert np.isfinite(straight.losses["total"]).all()
    corners = torch.tensor([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])
    with torch.no_grad():
        assert (straight.model(corners) - corners).abs().max() < 0.05
    ck = tmp_path / "h.ckpt"
    distill(sphere_side, sphere_side, matches, params, seed=0, progress=False, surfaces=(f, f),
            checkpoint_path=ck, stop_at=10)
    resumed = distill(sphere_side, sphere_side, matches, params, seed=0, progress=False, surfaces=(f, f),
                      checkpoint_path=ck)
    np.testing.assert_array_equal(straight.losses["total"], resumed.losses["total"])
    # a pl checkpoint must not be resumed as a neural run
    ck2 = tmp_path / "pl.ckpt"
    distill(sphere_side, sphere_side, matches, params, seed=0, progress=False, checkpoint_path=ck2, stop_at=10)
    with pytest.raises(Exception, match="different run"):
        distill(sphere_side, sphere_side, matches, params, seed=0, progress=False, surfaces=(f, f),
                checkpoint_path=ck2)
