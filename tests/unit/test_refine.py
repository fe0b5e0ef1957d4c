"""refine-map's algorithm: pull-back matrices, ZoomOut started from a map, the ground-truth-free check."""

import numpy as np
import pytest

from nssm.evaluation.metrics import identity_map, vertex_map_to_dense
from nssm.geometry.triangles import barycentric_interpolate
from nssm.maps.refine import (
    RefineParams,
    accept_refinement,
    mean_displacement,
    nearest_vertex,
    pullback_matrix,
    refine_dense_maps,
)

from conftest import icosphere


def ellipsoid(subdivisions=3):
    """An ellipsoid with three distinct axes: its Laplace-Beltrami eigenfunctions are not degenerate,
    so a map onto itself is determined by the spectrum up to the ellipsoid's 8 reflections/rotations."""
    V, F = icosphere(subdivisions)
    return V * np.array([1.0, 0.6, 0.35]), F


def test_pullback_matrix_rows_are_the_barycentric_weights():
    V, F = icosphere(1)
    face = np.array([0, 3, 7])
    bary = np.array([[1.0, 0.0, 0.0], [0.2, 0.3, 0.5], [1 / 3, 1 / 3, 1 / 3]])
    P = pullback_matrix(face, bary, F, len(V))
    assert P.shape == (3, len(V))
    np.testing.assert_allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0)
    # interpolating the vertex positions through P gives the mapped 3D points
    np.testing.assert_allclose(P @ V, barycentric_interpolate(V, F, face, bary), atol=1e-12)


def test_nearest_vertex_of_a_vertex_map_is_that_vertex():
    V, F = icosphere(2)
    target = np.random.default_rng(0).integers(0, len(V), size=50)
    assert np.array_equal(nearest_vertex(V, F, vertex_map_to_dense(target, len(V), F)), target)


def _scrambled_identity(V, F, fraction, seed=0):
    """The identity map of a mesh with ``fraction`` of its vertices sent to a random neighbour's
    neighbour: a noisy but correctly oriented map, as distill-map's are."""
    rng = np.random.default_rng(seed)
    nbrs = [set() for _ in range(len(V))]
    for a, b, c in F:
        nbrs[a] |= {b, c}
        nbrs[b] |= {a, c}
        nbrs[c] |= {a, b}
    target = np.arange(len(V))
    for i in rng.choice(len(V), size=int(fraction * len(V)), replace=False):
        ring2 = sorted(set().union(*(nbrs[j] for j in nbrs[i])) - {i})
        target[i] = rng.choice(ring2)
    return target


def test_zoomout_from_a_noisy_identity_recovers_the_identity():
    V, F = ellipsoid(3)
    noisy = _scrambled_identity(V, F, 0.5)
    dense = vertex_map_to_dense(noisy, len(V), F)
    out = refine_dense_maps(V, F, V, F, dense, dense, RefineParams(k_init=10, k_final=40, step=5))
    assert out["accepted_ab"] and out["accepted_ba"]
    before = np.mean(noisy == np.arange(len(V)))
    after = np.mean(out["vertex_ab"] == np.arange(len(V)))
    assert before < 0.55 and after > 0.97, (before, after)
    # the refined map is the identity, so its images moved back by about the noise's size, no more
    assert out["displacement_ab"] < 0.05


def test_refinement_of_the_exact_map_keeps_it():
    V, F = ellipsoid(2)
    dense = identity_map(len(V), F)
    out = refine_dense_maps(V, F, V, F, dense, dense, RefineParams(k_init=10, k_final=30, step=5))
    assert np.array_equal(out["vertex_ab"], np.arange(len(V)))
    assert out["displacement_ab"] == pytest.approx(0.0, abs=1e-12)
    assert out["inv_ab_before"] == 0.0 and out["inv_ab_after"] == 0.0


def test_check_rejects_orientation_reversal_and_large_moves():
    p = RefineParams(max_inv_increase=0.25, max_displacement=0.1)
    assert accept_refinement(0.03, 0.09, 0.05, p) == (True, "accepted")
    ok, reason = accept_refinement(0.03, 0.55, 0.05, p)
    assert not ok and "orientation" in reason
    ok, reason = accept_refinement(0.03, 0.05, 0.3, p)
    assert not ok and "moved 0.300" in reason


def test_a_mirrored_map_is_reported_as_inverted():
    """The mirror x -> -x of the ellipsoid is a perfect isometry but reverses orientation: the check's
    inversion test must see it (it is what ZoomOut converges to from a left/right-swapped start)."""
    from nssm.evaluation.metrics import inversions, project_to_surface

    V, F = ellipsoid(2)
    mirror = project_to_surface(V, F, V * np.array([-1.0, 1.0, 1.0]))
    assert inversions(F, V, F, mirror).inv > 0.95
    assert inversions(F, V, F, identity_map(len(V), F)).inv == 0.0
    assert mean_displacement(V, F, identity_map(len(V), F), mirror) > 0.1


def test_guided_start_keeps_the_orientation_of_our_map():
    """WKS cannot tell the ellipsoid from its mirror images: unguided, ZoomOut lands on one of its
    symmetries for most vertices. The guiding descriptors (B's coordinates pulled back through our
    noisy map) pick the identity out of the eight."""
    from nssm.baselines.zoomout import seeded_default_rng
    from nssm.maps.refine import guided_zoomout

    V, F = ellipsoid(2)
    noisy = _scrambled_identity(V, F, 0.5)
    pull = pullback_matrix(*vertex_map_to_dense(noisy, len(V), F), F, len(V))
    identity = np.arange(len(V))
    with seeded_default_rng(0):
        unguided = guided_zoomout(V, F, V, F, pull, RefineParams(guide_weight=0.0))
        guided = guided_zoomout(V, F, V, F, pull, RefineParams(guide_weight=1.0))
    assert np.mean(unguided == identity) < 0.5
    assert np.mean(guided == identity) > 0.97


def test_start_must_be_known():
    with pytest.raises(ValueError, match="refine_map.start"):
        RefineParams(start="zoomout")


def test_cones_follow_the_refined_map():
    from nssm.maps.refine import transferred_cones

    V, F = ellipsoid(2)
    shift = np.roll(np.arange(len(V)), 5)  # any vertex map A -> B
    inverse = np.argsort(shift)  # its exact inverse B -> A
    cones = np.array([0, 40, 100])
    np.testing.assert_array_equal(transferred_cones(cones, V, shift, inverse, use_ab=True), shift[cones])
    # from B -> A alone: the B vertex whose image is the cone
    np.testing.assert_array_equal(transferred_cones(cones, V, shift, inverse, use_ab=False), shift[cones])
