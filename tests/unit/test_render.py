"""render-views: view conventions, exact face ids, lifting without ray casting, lights, visibility, the stage."""

import json
import logging
import subprocess
import sys

import numpy as np
import pytest

from nssm.views import render
from nssm.artifact import read_artifact, write_artifact
from nssm.config import section_defaults
from nssm.errors import ConfigError, InputMeshError
from nssm.layout import layout_of
from nssm.data.meshio import read_mesh
from nssm.geometry.rotations import rot_y, rot_z

from conftest import REPO, cube, icosphere

RES, FOV, DIST = 112, 7.0, 15.0
FAST = {"n_yaw": 4, "n_roll": 2, "resolution": RES}


def normalised(V):
    """Like intake: longest bounding-box side 1, bounding-box centre at the origin."""
    V = np.asarray(V, dtype=np.float64)
    lo, hi = V.min(0), V.max(0)
    return (V - 0.5 * (lo + hi)) / (hi - lo).max()


@pytest.fixture(scope="module")
def creature():
    V, F = read_mesh(REPO / "data" / "toy" / "creature_A.off")
    return normalised(V), F


@pytest.fixture(scope="module")
def creature_views(creature):
    return render.render_views(*creature, FAST, progress=False)


def test_view_rotations_order_angles_and_yaw_shift():
    n_yaw, n_roll = 5, 3
    R, yaw, roll, elev = render.view_rotations(n_yaw, n_roll, [30.0])
    assert R.shape == (n_yaw * (n_roll + 1), 3, 3) and R.dtype == np.float64
    assert yaw.dtype == roll.dtype == np.int64 and elev.dtype == np.float64
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3)) and np.allclose(np.linalg.det(R), 1.0)
    for i in range(n_yaw):
        for j in range(n_roll):
            k = i * n_roll + j
            assert (yaw[k], roll[k], elev[k]) == (i, j, 0.0)
    step = rot_y(360.0 / n_yaw)
    for k in range(n_yaw * n_roll):  # rotating the mesh by one yaw step = the next yaw index
        nxt = ((yaw[k] + 1) % n_yaw) * n_roll + roll[k]
        assert np.allclose(R[k] @ step, R[nxt])
    # yaw 0: roll only; roll -90 degrees turns +Y (up) onto +X (image right)
    assert np.allclose(R[0] @ [0, 1, 0], [1, 0, 0])
    assert np.allclose(R[1], rot_z(-90.0 + 180.0 / n_roll))
    # yaw 90 degrees about +Y takes +X to -Z (right-handed)
    assert np.allclose(rot_y(90.0) @ [1, 0, 0], [0, 0, -1])
    elevated = np.flatnonzero(roll == -1)
    assert len(elevated) == n_yaw and np.all(elev[elevated] == 30.0) and np.array_equal(yaw[elevated], np.arange(n_yaw))
    assert np.allclose(R[elevated[0]] @ [0, 1, 0], [0, np.cos(np.pi / 6), np.sin(np.pi / 6)])  # top towards camera


def test_pixel_rays_conventions_and_projection_round_trip():
    pixels = np.array([[RES / 2, RES / 2], [0.5, 0.5], [RES - 0.5, 3.25], [17.0, 90.5]])
    origins, directions = render.pixel_rays(RES, FOV, DIST, pixels)
    assert np.allclose(origins, [0, 0, DIST]) and np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert np.allclose(directions[0], [0, 0, -1])
    assert directions[1, 0] < 0 and directions[1, 1] > 0  # top-left pixel: left (-x) and up (+y)
    assert directions[2, 0] > 0  # right column: +x
    # the image edge at the origin's depth is at the half field of view
    _, edge = render.pixel_rays(RES, FOV, DIST, np.array([[RES / 2, 0.0]]))
    assert np.degrees(np.arctan2(edge[0, 1], -edge[0, 2])) == pytest.approx(FOV / 2)
    points = origins + np.array([14.2, 15.0, 15.7, 14.9])[:, None] * directions
    back, depth = render.project_points(points, RES, FOV, DIST)
    assert np.allclose(back, pixels, atol=1e-9) and np.all(depth > 0)


def test_reference_caster_matches_brute_force():
    V, F = icosphere(1)
    V = normalised(V)
    R = render.view_rotations(3, 2)[0][3]
    res = 24
    ref = render.reference_face_ids(V, F, R, res, FOV, DIST)
    centres = np.arange(res) + 0.5
    xs, ys = np.meshgrid(centres, centres)
    O, D = render.pixel_rays(res, FOV, DIST, np.stack([xs.ravel(), ys.ravel()], 1))
    k, m = len(O), len(F)
    bary, t = render.intersect_faces(V @ R.T, F, np.tile(np.arange(m), k), np.repeat(O, m, 0), np.repeat(D, m, 0))
    t = np.where((bary >= 0).all(1) & (t > 0), t, np.inf).reshape(k, m)
    brute = np.where(np.isfinite(t.min(1)), t.argmin(1), -1).reshape(res, res)
    assert np.array_equal(ref, brute) and (ref >= 0).any()


def agreement(a, b):
    union = (a >= 0) | (b >= 0)
    return float((a == b)[union].mean())


def test_face_ids_agree_with_exact_ray_casting(creature, creature_views):
    V, F = creature
    for k, R in enumerate(creature_views["rotation"]):
        exact = render.reference_face_ids(V, F, R, RES, FOV, DIST)
        assert agreement(creature_views["face_id"][k], exact) >= 0.999, k


def test_rotating_the_mesh_by_a_yaw_step_shifts_the_yaw_index(creature, creature_views):
    V, F = creature
    turned = render.render_views(V @ rot_y(360.0 / FAST["n_yaw"]).T, F, FAST, progress=False)
    n_roll = FAST["n_roll"]
    for k in range(len(turned["rotation"])):
        shifted = ((k // n_roll + 1) % FAST["n_yaw"]) * n_roll + k % n_roll
        assert agreement(turned["face_id"][k], creature_views["face_id"][shifted]) >= 0.999


def test_views_follow_the_layout_and_image_matches_face_ids(creature_views):
    layout = {f.name: f for f in layout_of("render-views").fields}
    for name, field in layout.items():
        assert creature_views[name].dtype == np.dtype(field.dtype) and creature_views[name].ndim == len(field.shape)
    rgb, ids = creature_views["rgb"], creature_views["face_id"]
    assert rgb.shape == (8, RES, RES, 3) and ids.shape == (8, RES, RES)
    assert np.all(rgb[ids < 0] == 0)
    assert np.all(rgb.reshape(8, -1).max(1) == 255)  # each view rescaled to max 1
    assert creature_views["n_clipped_views"] == 0


def test_lift_pixels_reprojects_to_pixel_centres_on_the_mesh(creature, creature_views):
    V, F = creature
    rng = np.random.default_rng(0)
    for k in (0, 3, 6):
        R, ids = creature_views["rotation"][k], creature_views["face_id"][k]
        rows, cols = np.nonzero(ids >= 0)
        pick = rng.choice(len(rows), 200, replace=False)
        pixels = np.stack([cols[pick] + 0.5, rows[pick] + 0.5], 1)
        face, bary = render.lift_pixels(V, F, R, ids, pixels, RES, FOV, DIST)
        assert face.dtype == np.int64 and bary.dtype == np.float64
        assert np.array_equal(face, ids[rows[pick], cols[pick]])
        assert np.all(bary >= 0) and np.allclose(bary.sum(1), 1.0)  # on the named triangle
        points = np.einsum("ki,kij->kj", bary, V[F[face]])
        back, _ = render.project_points(points @ R.T, RES, FOV, DIST)
        assert np.abs(back - pixels).max() < 1e-6 * RES
        # the lifted point is the first surface point along the ray
        exact = render.reference_face_ids(V, F, R, RES, FOV, DIST)
        assert np.mean(exact[rows[pick], cols[pick]] == face) >= 0.99
    background = np.argwhere(ids < 0)[:3][:, ::-1] + 0.5
    face, bary = render.lift_pixels(V, F, R, ids, background, RES, FOV, DIST)
    assert np.all(face == -1) and np.isnan(bary).all()
    with pytest.raises(ValueError, match="inside the 112x112 image"):
        render.lift_pixels(V, F, R, ids, np.array([[RES + 1.0, 3.0]]), RES, FOV, DIST)


def test_coloured_lights_make_the_right_side_redder():
    V, F = icosphere(3)
    V = normalised(V)
    params = {"n_yaw": 1, "n_roll": 2, "resolution": 64}  # view 1: yaw 0, roll 0 (identity)
    coloured = render.render_views(V, F, params, progress=False)
    white = render.render_views(V, F, {**params, "lights": "white"}, progress=False)
    assert np.allclose(coloured["rotation"][1], np.eye(3))
    img = coloured["rgb"][1].astype(float)
    fg = coloured["face_id"][1] >= 0
    red = img[..., 0] - 0.5 * (img[..., 1] + img[..., 2])
    right, left = fg.copy(), fg.copy()
    right[:, :32], left[:, 32:] = False, False
    assert red[right].mean() > red[left].mean() + 10
    w = white["rgb"][1]
    assert np.array_equal(w[..., 0], w[..., 1]) and np.array_equal(w[..., 1], w[..., 2])
    assert np.array_equal(white["face_id"], coloured["face_id"]) and not np.array_equal(w, coloured["rgb"][1])


def test_shadows_darken_without_changing_face_ids(creature):
    V, F = creature
    lit = render.render_views(V, F, {**FAST, "n_yaw": 1}, progress=False)
    flat = render.render_views(V, F, {**FAST, "n_yaw": 1, "shadows": False}, progress=False)
    assert np.array_equal(lit["face_id"], flat["face_id"])
    assert not np.array_equal(lit["rgb"], flat["rgb"])


def test_unit_box_is_whole_in_every_view(caplog):
    V, F = cube()
    V = normalised(V)  # corners at distance 0.87 from the centre: the worst case of a unit bounding box
    views = render.render_views(V, F, {"resolution": 64}, progress=False)  # the default 20 x 10 grid
    ids = views["face_id"]
    border = np.concatenate([ids[:, 0], ids[:, -1], ids[:, :, 0], ids[:, :, -1]], axis=1)
    assert len(ids) == 200 and not (border >= 0).any() and views["n_clipped_views"] == 0
    with caplog.at_level(logging.WARNING, logger="nssm.views.render"):
        upstream = render.render_views(V, F, {"resolution": 64, "yfov_deg": 4.5}, progress=False)
    assert upstream["n_clipped_views"] > 0 and "touch the image border" in caplog.text


def test_bad_inputs_are_refused():
    V, F = icosphere(1)
    with pytest.raises(ConfigError, match="inside the mesh's bounding sphere"):
        render.render_views(V * 20, F, FAST, progress=False)
    with pytest.raises(ConfigError, match="'n_yaws' was unexpected"):
        render.render_views(V, F, {"n_yaws": 3}, progress=False)
    flat = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], dtype=float)
    square = np.array([[0, 1, 2], [0, 2, 3]])
    with pytest.raises(InputMeshError, match=r"square.off: view 1 \(yaw index 1, roll index 0\) shows no part"):
        render.render_views(flat, square, {"n_yaw": 4, "n_roll": 1, "resolution": 64}, progress=False,
                            source="square.off")


def fake_intake(path, V, F):
    n, m = len(V), len(F)
    write_artifact(path, "intake", {
        "vertices": np.asarray(V, dtype=np.float64), "faces": np.asarray(F, dtype=np.int64),
        "input_vertex_index": np.arange(n), "input_face_index": np.arange(m), "vertex_from_input": np.arange(n),
        "transform": np.eye(4), "transform_inverse": np.eye(4),
    }, params={}, attrs={"source_path": "made-up.off"})


def run_stage(*args):
    return subprocess.run([sys.executable, REPO / "stages" / "render-views.py", *map(str, args)],
                          capture_output=True, text=True)


def test_stage_writes_a_readable_artifact(tmp_path, creature):
    intake, out = tmp_path / "intake.h5", tmp_path / "views.h5"
    fake_intake(intake, *creature)
    result = run_stage("--intake", intake, "--out", out, "--n-yaw", 3, "--n-roll", 2, "--resolution", 64,
                       "--elevations-deg", 30, "--lights", "white")
    assert result.returncode == 0, result.stderr
    art = read_artifact(out, "render-views")
    assert art["rgb"].shape == (9, 64, 64, 3) and art["face_id"].shape == (9, 64, 64)
    assert list(art["roll_index"]) == [0, 1] * 3 + [-1] * 3 and list(art["elevation_deg"][-3:]) == [30.0] * 3
    assert art.attrs["resolution"] == 64 and art.attrs["lights"] == "white" and art.attrs["n_yaw"] == 3
    assert art.attrs["yfov_deg"] == section_defaults("render_views")["yfov_deg"] == 7.0
    assert art.attrs["n_clipped_views"] == 0 and art.attrs["code_fingerprint"]
    assert art.inputs["intake"]["path"] == str(intake) and art.params["elevations_deg"] == [30.0]
    assert json.loads(art.attrs["argv_json"])[-1] == "white"


def test_stage_refuses_a_mesh_that_a_view_does_not_hit(tmp_path):
    intake, out = tmp_path / "intake.h5", tmp_path / "views.h5"
    fake_intake(intake, [[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], [[0, 1, 2], [0, 2, 3]])
    result = run_stage("--intake", intake, "--out", out, "--n-yaw", 4, "--n-roll", 1, "--resolution", 64)
    assert result.returncode == 2
    assert "error: stage render-views failed:" in result.stderr and str(intake) in result.stderr
    assert "made-up.off" in result.stderr and "view 1 (yaw index 1, roll index 0)" in result.stderr
    assert "Traceback" not in result.stderr and not out.exists()
    missing = run_stage("--intake", tmp_path / "none.h5", "--out", out)
    assert missing.returncode == 2 and "run stage 'intake' first" in missing.stderr
