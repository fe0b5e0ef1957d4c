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


@pytest.mark.parametrize("area_normalize", [True, False])
def test_a_larger_source_is_refined_only_on_unit_areas(area_normalize):
    """The ellipsoid 1.7 times larger (2.9 times the area) onto itself: its mass-normalised eigenfunctions
    are 1.7 times smaller, so without area_normalize ZoomOut's nearest-neighbour map A -> B collapses onto a
    fraction of B's vertices; scaled to unit area first, it is the identity."""
    V, F = ellipsoid(3)
    dense = vertex_map_to_dense(_scrambled_identity(V, F, 0.5), len(V), F)
    out = refine_dense_maps(1.7 * V, F, V, F, dense, dense, RefineParams(area_normalize=area_normalize))
    exact = np.mean(out["vertex_ab"] == np.arange(len(V)))
    if area_normalize:
        assert exact > 0.97 and out["accepted_ab"], exact
    else:
        assert exact < 0.5 and len(np.unique(out["vertex_ab"])) < 0.5 * len(V), exact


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


@pytest.mark.parametrize("k_final, nit", [(100, 14), (60, 6), (20, 0)])
def test_guided_zoomout_ends_at_k_final_in_the_presets_steps(monkeypatch, k_final, nit):
    """k_final 100 is the zoomout baseline's own 30 -> 100 in 14 steps of 5; a smaller k_final stops earlier."""
    from pyFM.functional import FunctionalMapping

    from nssm.baselines.zoomout import seeded_default_rng
    from nssm.maps.refine import guided_zoomout

    calls = []
    original = FunctionalMapping.zoomout_refine

    def recorded(self, *args, **kwargs):
        calls.append(kwargs)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(FunctionalMapping, "zoomout_refine", recorded)
    V, F = ellipsoid(2)
    pull = pullback_matrix(*identity_map(len(V), F), F, len(V))
    with seeded_default_rng(0):
        vmap = guided_zoomout(V, F, V, F, pull, RefineParams(k_final=k_final))
    assert [(c["nit"], c["step"]) for c in calls] == [(nit, 5)]
    assert np.mean(vmap == np.arange(len(V))) > 0.97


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


def test_a_cone_sent_far_from_bs_own_stays_where_it_was():
    from nssm.maps.refine import guarded_cones

    from nssm.geometry.triangles import face_areas

    V, F = icosphere(3)  # about the unit sphere: sqrt(area) about sqrt(4 pi) = 3.54
    current = np.array([int(np.argmax(V[:, 0])), int(np.argmax(V[:, 1])), int(np.argmax(V[:, 2]))])
    near = int(np.argsort(np.linalg.norm(V - V[current[0]], axis=1))[1])  # a neighbour: ~0.04 sqrt(area)
    opposite = int(np.argmin(V[:, 1]))  # the antipode of cone 1: 2 / 3.54 = 0.56 sqrt(area) away
    apart = np.linalg.norm(V[opposite] - V[current[1]]) / np.sqrt(face_areas(V, F).sum())
    cones, notes = guarded_cones([near, opposite, current[2]], current, V, F, max_move=0.25)
    np.testing.assert_array_equal(cones, [near, current[1], current[2]])
    assert len(notes) == 1 and notes[0].startswith("cone 1 kept") and f"{apart:.3f}" in notes[0]
    unguarded, notes = guarded_cones([near, opposite, current[2]], current, V, F, max_move=1.0)
    np.testing.assert_array_equal(unguarded, [near, opposite, current[2]])
    assert notes == []


def dense_maps(vertex_ab, vertex_ba, FA, FB, n_a, n_b):
    face_ab, bary_ab = vertex_map_to_dense(vertex_ab, n_b, FB)
    face_ba, bary_ba = vertex_map_to_dense(vertex_ba, n_a, FA)
    return {"map_ab_face": face_ab, "map_ab_bary": bary_ab, "map_ba_face": face_ba, "map_ba_bary": bary_ba}


def test_match_disagreement_is_zero_on_the_matches_own_map_and_the_reflections_distance_otherwise():
    from nssm.maps.refine import match_disagreement

    V, F = ellipsoid(2)
    n = len(V)
    face, bary = identity_map(n, F)
    matches = {"src_face": face, "src_bary": bary, "tgt_face": face, "tgt_bary": bary}  # every vertex onto itself
    identity = np.arange(n)
    assert match_disagreement(V, F, V, F, dense_maps(identity, identity, F, F, n, n), matches) == pytest.approx(0, abs=1e-12)
    # the map x -> -x (both directions): each vertex's image lies 2|x| from its match
    mirrored = np.array([int(np.argmin(np.linalg.norm(V + v, axis=1))) for v in V])
    expected = np.median(np.linalg.norm(V - V[mirrored], axis=1)) / np.sqrt(
        0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum())
    got = match_disagreement(V, F, V, F, dense_maps(mirrored, mirrored, F, F, n, n), matches)
    assert got == pytest.approx(expected, rel=1e-9) and got > 0.5


@pytest.mark.parametrize("before, after, rejected", [
    (0.09, 0.23, True),    # 2.5 times and 0.14 farther: a refinement gone astray
    (0.016, 0.025, False),  # 1.6 times but only 0.009 farther: near-perfect maps
    (0.08, 0.10, False),   # 1.25 times: what a better refined map shows
])
def test_final_check_needs_both_the_ratio_and_the_increase(before, after, rejected):
    from nssm.maps.refine import final_check

    why = final_check(before, after, max_ratio=1.5, max_increase=0.02)
    assert (why is not None) == rejected
    if rejected:
        assert f"{after:.3f}" in why and f"{before:.3f}" in why


@pytest.mark.parametrize("ab, ba, require_both, refined", [
    (True, True, True, True), (True, False, True, False), (False, True, True, False),
    (True, False, False, True), (False, True, False, True), (False, False, False, False),
])
def test_refine_map_distils_again_only_where_the_directions_it_needs_passed(ab, ba, require_both, refined):
    from nssm.maps.refine import directions_pass

    assert directions_pass(ab, ba, require_both) is refined


def test_match_fit_is_zero_on_its_own_vertex_map_and_the_mean_distance_to_a_reflection_otherwise():
    from nssm.maps.refine import match_fit

    V, F = ellipsoid(2)
    n = len(V)
    identity = vertex_map_to_dense(np.arange(n), n, F)
    assert match_fit(V, F, identity, np.arange(n)) == pytest.approx(0, abs=1e-12)
    # h distilled into x -> -x while its matches said identity: each image lies 2|x| away, on average
    mirrored = np.array([int(np.argmin(np.linalg.norm(V + v, axis=1))) for v in V])
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    expected = np.linalg.norm(V - V[mirrored], axis=1).mean() / np.sqrt(area)
    got = match_fit(V, F, vertex_map_to_dense(mirrored, n, F), np.arange(n))
    assert got == pytest.approx(expected, rel=1e-9) and got > 0.5
    # the mean, not the median: a fifth of the vertices sent across counts
    fifth = np.where(np.arange(n) % 5 == 0, mirrored, np.arange(n))
    partly = match_fit(V, F, vertex_map_to_dense(fifth, n, F), np.arange(n))
    assert partly == pytest.approx(np.linalg.norm(V - V[fifth], axis=1).mean() / np.sqrt(area), rel=1e-9)
    assert 0.1 < partly < got


def test_fit_check_rejects_the_direction_farthest_from_its_matches():
    from nssm.maps.refine import fit_check

    assert fit_check({"ab": 0.12, "ba": 0.15}, max_fit=0.19) is None
    why = fit_check({"ab": 0.12, "ba": 0.224}, max_fit=0.19)
    assert why is not None and "B -> A" in why and "0.224" in why and "0.19" in why
    assert fit_check({}, max_fit=0.19) is None  # no direction was distilled from
    # only the directions h was fitted to: a rejected direction's stored vertex map is our own map's
    assert fit_check({"ab": 0.12, "ba": 0.224}, max_fit=0.19, accepted={"ab": True, "ba": False}) is None
    assert "A -> B" in fit_check({"ab": 0.3, "ba": 0.224}, max_fit=0.19, accepted={"ab": True, "ba": False})


def test_match_fits_scores_each_direction_on_its_own_target():
    from nssm.maps.refine import match_fit, match_fits

    V, F = ellipsoid(2)
    VB = V * 2.0  # B twice A's size: its fit is divided by sqrt(area(B)), four times A's area
    n = len(V)
    mirrored = np.array([int(np.argmin(np.linalg.norm(V + v, axis=1))) for v in V])
    dense_ab, dense_ba = vertex_map_to_dense(mirrored, n, F), vertex_map_to_dense(np.arange(n), n, F)
    maps = {"map_ab_face": dense_ab[0], "map_ab_bary": dense_ab[1], "map_ba_face": dense_ba[0], "map_ba_bary": dense_ba[1]}
    fits = match_fits(V, F, VB, F, maps, {"ab": np.arange(n), "ba": np.arange(n)})
    assert fits["ba"] == pytest.approx(0, abs=1e-12)
    assert fits["ab"] == pytest.approx(match_fit(VB, F, dense_ab, np.arange(n)), rel=1e-12)
    assert fits["ab"] == pytest.approx(match_fit(V, F, dense_ab, np.arange(n)), rel=1e-9)  # scale-free


@pytest.mark.parametrize("n_refined, n_distill, rejected", [
    (313, 0, True),  # SHREC'07 225 -> 224: one fold of 313 of 12148 triangles (2.6 %), distill-map's none
    (120, 49, False),  # SHREC'07 45 -> 44 at 10794 triangles: 0.7 % more
    (1, 0, False),
    (49, 120, False),  # fewer folds than distill-map's is never a reason
])
def test_flip_check_rejects_only_many_more_folds_than_distill_maps(n_refined, n_distill, rejected):
    from nssm.maps.refine import flip_check

    n_triangles = 12148 if n_refined == 313 else 10794
    why = flip_check(n_refined, n_distill, n_triangles, max_extra=0.01)
    assert (why is not None) is rejected
    if rejected:
        assert f"{n_refined} of A's {n_triangles}" in why and "0.01" in why


FINAL_PARAMS = {"final_check_max_ratio": 1.5, "final_check_max_increase": 0.02, "final_check_max_fit": 0.19,
                "final_check_max_extra_flipped": 0.01}


@pytest.mark.parametrize("before, after, fits, n_flipped, distill_flipped, expected", [
    (0.05, 0.05, {"ab": 0.02, "ba": 0.03}, 0, None, None),  # passes all: no extraction of distill-map's maps
    (0.05, 0.20, {"ab": 0.30, "ba": 0.03}, 500, None, "matches"),  # the first criterion wins, the rest unjudged
    (0.05, 0.05, {"ab": 0.30, "ba": 0.03}, 500, None, "fit"),
    (0.05, 0.05, {"ab": 0.02, "ba": 0.03}, 313, 0, "flips"),  # 313 of 12148 beyond distill-map's none
    (0.05, 0.05, {"ab": 0.02, "ba": 0.03}, 120, 100, None),
])
def test_final_verdict_applies_the_criteria_in_order_and_extracts_only_where_a_fold_needs_it(
        before, after, fits, n_flipped, distill_flipped, expected):
    from nssm.maps.refine import FINAL_CHECK_CRITERIA, final_verdict

    calls = []

    def distill_count():
        calls.append(1)
        assert distill_flipped is not None, "distill-map's folds extracted where no criterion needs them"
        return distill_flipped

    verdict = final_verdict(before, after, fits, {"ab": True, "ba": True}, n_flipped, distill_count, 12148, FINAL_PARAMS)
    if expected is None:
        assert verdict is None
    else:
        criterion, why = verdict
        assert criterion == expected and criterion in FINAL_CHECK_CRITERIA and why
    assert len(calls) == (1 if distill_flipped is not None else 0)


def test_final_verdict_names_the_first_criterion_an_older_artifact_cannot_be_judged_by():
    from nssm.maps.refine import final_verdict

    never = lambda: pytest.fail("distill-map's folds asked for")  # noqa: E731
    assert final_verdict(0.05, 0.05, None, {"ab": True, "ba": True}, None, never, 100, FINAL_PARAMS) == ("fit", None)
    assert final_verdict(0.05, 0.05, {"ab": 0.02, "ba": 0.02}, {"ab": True, "ba": True}, None, never, 100,
                         FINAL_PARAMS) == ("flips", None)
    # a rejection by the matches needs neither
    assert final_verdict(0.05, 0.2, None, {"ab": True, "ba": True}, None, never, 100, FINAL_PARAMS)[0] == "matches"


def test_round_trip_keeps_the_consistent_correspondences_and_drops_a_collapsed_patch():
    """Identity maps both ways come back exactly; where A -> B sends a patch of A onto one vertex of B, B -> A
    brings that vertex back to one vertex of the patch only, so the rest of the patch is dropped."""
    from nssm.maps.refine import round_trip_errors, round_trip_keep, vertex_matches

    V, F = ellipsoid(2)
    n = len(V)
    identity = np.arange(n)
    assert np.allclose(round_trip_errors(V, F, identity, identity), 0.0)
    patch = np.flatnonzero(np.linalg.norm(V - V[0], axis=1) < 0.3)
    assert 3 < len(patch) < n // 4
    vertex_ab = identity.copy()
    vertex_ab[patch] = 0  # the patch collapses onto B's vertex 0, whose B -> A image is A's vertex 0
    keep_a, keep_b = round_trip_keep(V, F, V, F, vertex_ab, identity, max_round_trip=0.02)
    assert set(np.flatnonzero(~keep_a)) == set(patch) - {0}
    # B -> A is the identity, but A -> B sends the patch's images on to B's vertex 0: the same vertices drop on B
    assert set(np.flatnonzero(~keep_b)) == set(patch) - {0}
    matches = vertex_matches(vertex_ab, identity, F, F, keep=(keep_a, keep_b))
    assert len(matches["src_face"]) == 2 * (n - (len(patch) - 1))
    # 0 turns the filter off
    assert all(k.all() for k in round_trip_keep(V, F, V, F, vertex_ab, identity, max_round_trip=0.0))


@pytest.mark.parametrize("n_domain, expected", [(0, 256), (128, 128)])
def test_the_second_distillation_samples_its_own_domain_count_or_distill_maps(n_domain, expected):
    from nssm.config import section_defaults
    from nssm.stages.refine_map import refine_distill_params

    distill_params = {**section_defaults("distill_map"), "n_domain": 256}
    params = {**section_defaults("refine_map"), "n_domain": n_domain}
    dp = refine_distill_params(params, distill_params, warm_start=False)
    assert dp.n_domain == expected
    assert (dp.n_matches, dp.iterations) == (params["n_matches"], params["iterations"])  # refine-map's own keys


def test_a_fresh_h_takes_refine_maps_width_and_depth_and_keeps_the_rest():
    from nssm.config import section_defaults
    from nssm.maps.distill import MapNetConfig
    from nssm.stages.refine_map import fresh_h_config

    params = {**section_defaults("refine_map"), "h_width": 96, "h_blocks": 2}
    base = MapNetConfig(activation="silu")
    got = fresh_h_config(params, base)
    assert (got.width, got.n_blocks, got.activation, got.fourier_octaves) == (96, 2, "silu", 0)
    assert fresh_h_config(params, base, fourier_octaves=4).fourier_octaves == 4
    defaults = fresh_h_config(section_defaults("refine_map"), MapNetConfig())
    assert defaults == MapNetConfig()  # the defaults: distill-map's network, unchanged


def test_the_pairs_spectral_cache_computes_each_shapes_eigenpairs_once_and_changes_no_map(monkeypatch):
    from pyFM.mesh import TriMesh

    V, F = ellipsoid(3)
    VB = V * np.array([1.0, 1.1, 0.9])  # another shape, so A's and B's eigenpairs differ
    dense = vertex_map_to_dense(_scrambled_identity(V, F, 0.3), len(V), F)
    params = RefineParams()
    fresh = refine_dense_maps(V, F, VB, F, dense, dense, params)
    computed = []
    original = TriMesh.compute_spectrum

    def counted(self, *args, **kwargs):
        computed.append(len(self.vertices))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(TriMesh, "compute_spectrum", counted)
    spectral = {}
    first = refine_dense_maps(V, F, VB, F, dense, dense, params, spectral=spectral)
    again = refine_dense_maps(V, F, VB, F, dense, dense, params, spectral=spectral)  # a further round
    assert len(computed) == 2 and set(spectral) == {"A", "B"}  # once per shape, for both directions and rounds
    for out in (first, again):
        for tag in ("ab", "ba"):
            assert np.array_equal(out[f"vertex_{tag}"], fresh[f"vertex_{tag}"])
            assert out[f"displacement_{tag}"] == fresh[f"displacement_{tag}"]
