"""Embedded features, alignment by view-string matching, and the per-view match rule."""

import numpy as np
import pytest

from nssm.config import section_defaults
from nssm.views.features import align_views, embedded_align_columns, embedded_features, patch_centres, resolve_backend
from nssm.data.intake import intake_mesh
from nssm.matching.matches import alignment_scores, best_buddies, choose_shift, match_view
from nssm.data.meshio import read_mesh
from nssm.views.render import render_views

from conftest import REPO

FEATURE_PARAMS = section_defaults("vit_features")


def test_best_buddies_and_the_union_rule():
    a = np.eye(4)
    b = np.eye(4)[[2, 0, 3, 1]]
    assert best_buddies(a, b) == 4
    ia, ib, sim, mutual = match_view(a, b)
    assert sorted(zip(ia, ib)) == [(0, 1), (1, 3), (2, 0), (3, 2)] and mutual.all() and np.allclose(sim, 1)
    # B has a duplicate of A's patch 0: both B patches point at it, A's patch 0 points at one of them
    b2 = np.stack([a[0], a[0], a[1]])
    ia, ib, _, mutual = match_view(a[:2], b2)
    pairs = set(zip(ia.tolist(), ib.tolist()))
    assert {(0, 0), (0, 1), (1, 2)} <= pairs and mutual.sum() == 2


def test_alignment_recovers_a_cyclic_shift_of_synthetic_views():
    rng = np.random.default_rng(0)
    n, k = 12, 5
    desc_a = rng.normal(size=(n, 4, 4, 8))
    desc_b = np.roll(desc_a, k, axis=0) + 0.05 * rng.normal(size=desc_a.shape)  # B view i+k = A view i
    fg = np.ones((n, 4, 4), dtype=bool)
    scores = alignment_scores(desc_a, fg, desc_b, fg)
    assert choose_shift(scores) == k and scores[k] == 16 * n


def test_ties_go_to_the_smallest_rotation():
    assert choose_shift(np.array([1.0, 3.0, 0.0, 3.0, 3.0])) == 1
    assert choose_shift(np.array([2.0, 0.0, 0.0, 0.0, 2.0])) == 0


def test_auto_backend_falls_back_to_embedded(tmp_path):
    assert resolve_backend({**FEATURE_PARAMS, "onnx_path": str(tmp_path / "none.onnx")}) == "embedded"
    (tmp_path / "m.onnx").write_bytes(b"x")
    assert resolve_backend({**FEATURE_PARAMS, "onnx_path": str(tmp_path / "m.onnx")}) == "dinov2"


def _toy(rotation_deg=0.0):
    V, F = read_mesh(REPO / "data" / "toy" / "creature_A.off")
    t = np.radians(rotation_deg)
    Ry = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    r = intake_mesh(V @ Ry.T, F, "toy", section_defaults("intake"))
    return r.vertices, r.faces


def _views(V, F, n_yaw=20, n_roll=1, resolution=112):
    params = {**section_defaults("render_views"), "n_yaw": n_yaw, "n_roll": n_roll, "resolution": resolution}
    views = render_views(V, F, params, progress=False)
    views.update(resolution=resolution, yfov_deg=params["yfov_deg"], camera_distance=params["camera_distance"])
    return views


def test_embedded_features_are_deterministic_and_foreground_is_coverage():
    V, F = _toy()
    views = _views(V, F, n_yaw=4, n_roll=2)
    a = embedded_features(V, F, views, FEATURE_PARAMS, progress=False)
    b = embedded_features(V, F, views, FEATURE_PARAMS, progress=False)
    assert a["match"].shape == (8, 8, 8, FEATURE_PARAMS["embedded_n_descriptors"] + 5)
    assert np.array_equal(a["match"], b["match"])
    centres = patch_centres(112, 14).astype(int)
    covered = views["face_id"][:, centres[:, 1], centres[:, 0]] >= 0
    assert np.array_equal(a["foreground"].reshape(8, -1), covered)
    assert np.all(a["match"][~a["foreground"]] == 0)


@pytest.mark.parametrize("k", [3, 10])
def test_embedded_alignment_recovers_a_known_yaw(k):
    """B = A rotated by k yaw steps about +Y: A's view i is B's view i - k, so the shift is -k."""
    n_yaw = 20
    VA, FA = _toy()
    VB, FB = _toy(360.0 * k / n_yaw)
    # n_roll=2 has a roll-0 view (n_roll=1 would be roll -90), the one full runs align on
    va, vb = _views(VA, FA, n_roll=2), _views(VB, FB, n_roll=2)
    fa = embedded_features(VA, FA, va, FEATURE_PARAMS, progress=False)
    fb = embedded_features(VB, FB, vb, FEATURE_PARAMS, progress=False)
    views = align_views(va["yaw_index"], va["roll_index"], n_yaw, 2)
    cols = embedded_align_columns(FEATURE_PARAMS)  # the alignment descriptor, as run_vit_features stores it
    scores = alignment_scores(fa["match"][views][..., cols], fa["foreground"][views], fb["match"][views][..., cols],
                              fb["foreground"][views])
    assert choose_shift(scores) == (-k) % n_yaw
