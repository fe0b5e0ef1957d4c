"""Alignment on the surfaces (align method `surface`) and the ground-truth yaw used to score alignment."""

import sys
from pathlib import Path

import numpy as np
import pytest

from nssm.config import section_defaults
from nssm.views.features import wave_kernel_signature
from nssm.data.intake import intake_mesh
from nssm.matching.matches import (
    farthest_point_samples,
    resolve_align_method,
    surface_alignment,
    surface_samples,
    trimmed_yaw_fit,
    yaw_difference_deg,
)

from nssm.data.meshio import read_mesh
from nssm.geometry.rotations import rot_y as _rot_y

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))  # benchmark-only helpers
from match_quality import ground_truth_yaw, nearest_shift, yaw_error_deg  # noqa: E402

from conftest import REPO

ALIGN = section_defaults("align")
FEATURES = section_defaults("vit_features")


def _toy(rotation_deg=0.0):
    V, F = read_mesh(REPO / "data" / "toy" / "creature_A.off")
    r = intake_mesh(V @ _rot_y(rotation_deg).T, F, "toy", section_defaults("intake"))
    return r.vertices, r.faces


def _samples(V, F):
    wks = wave_kernel_signature(V, F, FEATURES["embedded_n_eigenpairs"], FEATURES["embedded_n_descriptors"])
    return surface_samples(V, F, wks, ALIGN["surface_samples"])


@pytest.fixture(scope="module")
def toy_a():
    return _samples(*_toy())


@pytest.mark.parametrize("rotation_deg", [54.0, 180.0, 250.0])
def test_surface_alignment_recovers_a_known_yaw(toy_a, rotation_deg):
    """B = A turned by rotation_deg about +Y; 250 deg lies between grid steps (18 deg each)."""
    n_yaw = 20
    scores, shift, refined = surface_alignment(toy_a, _samples(*_toy(rotation_deg)), n_yaw,
                                               ALIGN["surface_position_weight"], ALIGN["surface_normal_weight"],
                                               ALIGN["surface_refine_candidates"])
    assert shift == nearest_shift(rotation_deg, n_yaw)
    assert yaw_difference_deg(refined, rotation_deg) < 3.0
    assert scores.shape == (n_yaw,) and scores.argmax() == nearest_shift(rotation_deg, n_yaw)


def test_without_refinement_the_best_grid_shift_is_kept(toy_a):
    scores, shift, refined = surface_alignment(toy_a, _samples(*_toy(90.0)), 20, 0.5, 0.5, refine_candidates=0)
    assert shift == scores.argmax() == 15 and refined == pytest.approx(90.0)


def test_farthest_point_samples_are_deterministic_and_spread():
    rng = np.random.default_rng(1)
    cube_corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    points = np.vstack([cube_corners, 0.2 + 0.6 * rng.random((200, 3))])
    first = farthest_point_samples(points, 8)
    assert np.array_equal(first, farthest_point_samples(points, 8))
    assert sorted(first) == list(range(8))  # the 8 corners are farthest from everything inside
    assert np.array_equal(farthest_point_samples(points, 500), np.arange(len(points)))


def test_trimmed_yaw_fit_ignores_a_minority_of_outliers():
    rng = np.random.default_rng(2)
    pa = rng.normal(size=(400, 3))
    pb = pa @ _rot_y(37.0).T + np.array([0.3, -0.1, 2.0])
    pb[:120] = rng.normal(size=(120, 3)) * 3  # a limb in another pose
    assert trimmed_yaw_fit(pa, pb, keep=0.5) == pytest.approx(37.0, abs=1e-6)


def test_ground_truth_yaw_and_shift_conventions_agree_with_the_align_stage():
    rng = np.random.default_rng(3)
    VA = rng.normal(size=(300, 3))
    ids = np.arange(300)
    n_yaw = 20
    for shift in (0, 3, 17):
        yaw_of_b = (-shift % n_yaw) * 360.0 / n_yaw  # what run_align writes as yaw_deg_of_b
        VB = VA @ _rot_y(yaw_of_b).T
        assert yaw_difference_deg(ground_truth_yaw(VA, VB, ids, ids), yaw_of_b) == pytest.approx(0.0, abs=1e-6)
        assert nearest_shift(yaw_of_b, n_yaw) == shift
        assert yaw_error_deg(shift, n_yaw, yaw_of_b) == pytest.approx(0.0, abs=1e-9)
        assert yaw_error_deg((shift + 1) % n_yaw, n_yaw, yaw_of_b) == pytest.approx(18.0)


def test_auto_method_follows_the_backend():
    assert resolve_align_method({"method": "auto"}, "embedded") == "surface"
    assert resolve_align_method({"method": "auto"}, "dinov2") == "views"
    assert resolve_align_method({"method": "views"}, "embedded") == "views"
