"""Body landmarks (nssm.views.pose): the geometry around the pose model, and the model itself on FAUST humans."""

import json

import numpy as np
import pytest

from nssm.config import section_defaults
from nssm.views.pose import (
    LANDMARK_NAMES,
    USED,
    choose_turns,
    crossed_landmarks,
    landmark_block,
    landmark_names_json,
    landmark_proximity,
    resolve_landmarks,
    shared_columns,
    weighted_medoid,
    _snap_to_foreground,
)

from conftest import REPO

FEATURES = section_defaults("vit_features")
MODEL = REPO / FEATURES["landmark_model_path"]


def test_the_medoid_follows_the_weighted_majority():
    points = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [5, 0, 0], [5.1, 0, 0]], float)
    assert weighted_medoid(points, np.ones(5)) in (0, 1, 2)  # a view that swapped left and right is outvoted
    assert weighted_medoid(points, np.array([1, 1, 1, 10, 10.0])) in (3, 4)


def test_each_view_keeps_the_turn_the_other_views_agree_with():
    """Eight views, four crop turns each: under the right turn (random per view) a view's lifts lie within 0.02
    of ten fixed points, under the others anywhere in the unit cube; the right turn is chosen in every view,
    and a view whose turns all agree equally keeps turn 0."""
    rng = np.random.default_rng(3)
    truth = rng.uniform(size=(10, 3))
    right = rng.integers(0, 4, size=8)

    def lifts(points, slots):
        return {int(s): (0, None, points[s], 1.0) for s in slots}

    candidates = []
    for v in range(8):
        slots = rng.choice(10, size=7, replace=False)  # each view sees seven of the ten
        candidates.append([lifts(truth + rng.normal(scale=0.01, size=truth.shape), slots) if t == right[v]
                           else lifts(rng.uniform(size=truth.shape), slots) for t in range(4)])
    assert choose_turns(candidates, radius=0.05) == right.tolist()
    same = lifts(truth, range(10))
    assert choose_turns(candidates + [[same, same, same, same]], radius=0.05)[-1] == 0


def test_a_landmark_off_the_silhouette_snaps_to_the_nearest_covered_pixel():
    face_id = -np.ones((10, 10), int)
    face_id[5, 7] = 3
    assert np.allclose(_snap_to_foreground(np.array([5.2, 5.5]), face_id, 3), [7.5, 5.5])
    assert _snap_to_foreground(np.array([0.5, 0.5]), face_id, 2) is None


def test_proximity_is_a_gaussian_of_the_geodesic_distance():
    """On the unit sphere the distance to a pole is the polar angle: the field must give it back."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=4)
    V, F = np.asarray(sphere.vertices), np.asarray(sphere.faces, np.int64)
    top = int(np.argmax(V[:, 1]))
    face = int(np.flatnonzero((F == top).any(1))[0])
    bary = (F[face] == top).astype(float)
    sigma = 0.15
    field = landmark_proximity(V, F, np.array([face, -1]), np.array([bary, [np.nan] * 3]), sigma)
    assert field.shape == (len(V), 2) and np.all(field[:, 1] == 0)  # a landmark not found contributes nothing
    assert field[top, 0] == pytest.approx(1.0, abs=1e-3)
    scale = sigma * np.sqrt(sphere.area)
    angle = np.arccos(np.clip(V[:, 1] / np.linalg.norm(V, axis=1), -1, 1))
    band = (angle > 0.3) & (angle < 1.6)  # beyond, the Gaussian is below float32's resolution of a distance
    recovered = scale * np.sqrt(-2 * np.log(field[band, 0]))
    assert np.abs(recovered - angle[band]).max() < 0.05


def test_blocks_are_unit_rows_of_the_shared_columns():
    prox = np.array([[3.0, 4.0, 9.0], [0.0, 0.0, 1.0]], np.float32)
    block = landmark_block(prox, np.array([0, 1]), 2.0)
    assert np.allclose(block, [[1.2, 1.6], [0.0, 0.0]])  # a vertex far from every landmark stays 0
    a = {"landmark_usable": np.array([True, True, False])}
    b = {"landmark_usable": np.array([False, True, True])}
    assert shared_columns(a, b).tolist() == [1]
    assert shared_columns(a, {}).tolist() == []  # an artifact from before landmarks: none shared
    assert landmark_names_json([0, 3]) == f'["{LANDMARK_NAMES[USED[0]]}", "{LANDMARK_NAMES[USED[3]]}"]'


def test_auto_turns_landmarks_off_without_the_model(tmp_path):
    params = {**FEATURES, "landmarks": "auto", "landmark_model_path": str(tmp_path / "none.tflite")}
    assert resolve_landmarks(params)[0] == "off"
    assert resolve_landmarks({**params, "landmarks": "off"})[0] == "off"
    assert resolve_landmarks({**params, "landmarks": "pose"})[0] == "pose"  # pose insists (and fails loudly later)


def test_pose_without_the_model_says_how_to_get_it(tmp_path):
    from nssm.views.pose import PoseError, PoseLandmarker

    with pytest.raises(PoseError, match="fetch_pose_model"):
        PoseLandmarker(tmp_path / "none.tflite")


@pytest.fixture(scope="module")
def faust_landmarks(shared_data):
    """Landmarks of two FAUST scans in different poses (intake, upright renders, the model), and their GT."""
    pytest.importorskip("ai_edge_litert")
    if not MODEL.is_file():
        pytest.skip(f"{MODEL} not found (python scripts/fetch_pose_model.py)")
    from nssm.data.groundtruth import faust_r_gt
    from nssm.data.intake import intake_mesh
    from nssm.data.meshio import read_mesh
    from nssm.views.pose import PoseLandmarker, shape_landmarks
    from nssm.views.render import render_views

    root = shared_data / "faust_r"
    render = {**section_defaults("render_views"), "n_yaw": 10}
    model = PoseLandmarker(MODEL)
    out = {}
    for name in ("tr_reg_000", "tr_reg_001"):
        V0, F0 = read_mesh(root / "vtx_5k" / f"{name}.off")
        mesh = intake_mesh(V0, F0, name, section_defaults("intake"))
        views = render_views(mesh.vertices, mesh.faces, render, progress=False)
        views.update(resolution=render["resolution"], yfov_deg=render["yfov_deg"],
                     camera_distance=render["camera_distance"], n_roll=render["n_roll"])
        found = shape_landmarks(mesh.vertices, mesh.faces, views, model, FEATURES, progress=False)
        out[name] = (mesh, found)
    x_ids, y_ids, _ = faust_r_gt(root, "tr_reg_000", "tr_reg_001")
    return out, x_ids, y_ids


def test_the_pose_model_finds_the_same_body_parts_on_two_people(faust_landmarks):
    """Under FAUST's ground truth each usable landmark of one scan lies near the same landmark of the
    other, and nearer to it than to its left/right twin: the model's labels are semantic and sided."""
    out, x_ids, y_ids = faust_landmarks
    (mesh_a, la), (mesh_b, lb) = out["tr_reg_000"], out["tr_reg_001"]
    assert la["n_views_posed"] >= 0.8 * la["n_views"] and lb["n_views_posed"] >= 0.8 * lb["n_views"]
    gx, gy = mesh_a.vertex_from_input[x_ids], mesh_b.vertex_from_input[y_ids]
    sqrt_area = np.sqrt(mesh_b.area)
    usable = np.flatnonzero((la["confidence"] >= 0.5) & (lb["confidence"] >= 0.5))
    assert len(usable) >= 12
    errors, sided = [], 0
    names = [LANDMARK_NAMES[k] for k in USED]
    for slot in usable:
        j = np.argmin(np.linalg.norm(mesh_a.vertices[gx] - la["xyz"][slot], axis=1))
        image = mesh_b.vertices[gy[j]]  # the ground truth's image of A's landmark
        errors.append(np.linalg.norm(image - lb["xyz"][slot]) / sqrt_area)
        name = names[slot]
        twin = name.replace("left", "right") if "left" in name else name.replace("right", "left")
        if twin != name and lb["confidence"][names.index(twin)] >= 0.5:
            sided += np.linalg.norm(image - lb["xyz"][slot]) < np.linalg.norm(image - lb["xyz"][names.index(twin)])
    assert np.median(errors) < 0.06 and np.max(errors) < 0.2
    assert sided >= 8


def test_a_person_lying_down_is_found_with_turned_crops(faust_landmarks, shared_data):
    """FAUST's tr_reg_000 laid on its side (head along +X): upright crops show the model a person lying across
    every view; with landmark_turns the same landmarks are found as on the standing scan (they are the same
    vertices), and more of them than without."""
    from nssm.data.intake import intake_mesh
    from nssm.data.meshio import read_mesh
    from nssm.views.pose import PoseLandmarker, n_usable, shape_landmarks
    from nssm.views.render import render_views

    out, _, _ = faust_landmarks
    standing_mesh, standing = out["tr_reg_000"]
    V0, F0 = read_mesh(shared_data / "faust_r" / "vtx_5k" / "tr_reg_000.off")
    lay = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # +Y (up) -> +X
    mesh = intake_mesh(V0 @ lay.T, F0, "lying", section_defaults("intake"))
    render = {**section_defaults("render_views"), "n_yaw": 10}
    views = render_views(mesh.vertices, mesh.faces, render, progress=False)
    views.update(resolution=render["resolution"], yfov_deg=render["yfov_deg"],
                 camera_distance=render["camera_distance"], n_roll=render["n_roll"])
    model = PoseLandmarker(MODEL)
    upright = shape_landmarks(mesh.vertices, mesh.faces, views, model, {**FEATURES, "landmark_turns": False},
                              progress=False)
    turned = shape_landmarks(mesh.vertices, mesh.faces, views, model, {**FEATURES, "landmark_turns": True},
                             progress=False)
    assert turned["n_turned"] >= 0.5 * turned["n_views"]
    assert n_usable(upright, FEATURES) < 3 and n_usable(turned, FEATURES) >= 12  # measured: 0 and 17
    # where the standing scan's landmarks are on the lying one: the same input vertex
    both = np.flatnonzero((turned["confidence"] >= 0.5) & (standing["confidence"] >= 0.5))
    assert len(both) >= 10
    sqrt_area = np.sqrt(mesh.area)
    errors = []
    for slot in both:
        corner = standing_mesh.faces[standing["face"][slot], np.argmax(standing["bary"][slot])]
        source = int(np.flatnonzero(standing_mesh.vertex_from_input == corner)[0])
        errors.append(np.linalg.norm(mesh.vertices[mesh.vertex_from_input[source]] - turned["xyz"][slot]) / sqrt_area)
    assert np.median(errors) < 0.06, errors


def test_a_person_lying_down_is_stood_up_and_a_standing_one_left(shared_data, tmp_path, caplog):
    """intake.upright on FAUST's tr_reg_000 laid on its side (head along +X): the pose model's body axis points
    along +X, so the stage turns the scan, and the turned scan's body axis is near +Y (its landmarks are found
    upright); the standing scan is left as it is, bit for bit, and a toy creature (no person) too."""
    pytest.importorskip("ai_edge_litert")
    if not MODEL.is_file():
        pytest.skip(f"{MODEL} not found (python scripts/fetch_pose_model.py)")
    from nssm.artifact import read_artifact
    from nssm.cli import Context
    from nssm.data.meshio import read_mesh, write_off
    from nssm.stages import intake as intake_stage
    from nssm.views.pose import PoseLandmarker, body_axis

    V0, F0 = read_mesh(shared_data / "faust_r" / "vtx_5k" / "tr_reg_000.off")
    lay = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # +Y (up) -> +X
    meshes = {"standing": (V0, F0), "lying": (V0 @ lay.T, F0)}
    params = section_defaults("intake")
    art = {}
    for name, (V, F) in meshes.items():
        write_off(tmp_path / f"{name}.off", V, F)
        for rule in ("pose", "off"):
            intake_stage.run({"mesh": tmp_path / f"{name}.off"}, tmp_path / f"{name}-{rule}.h5",
                             {**params, "upright": rule}, Context())
            art[name, rule] = read_artifact(tmp_path / f"{name}-{rule}.h5", "intake")
    lying = art["lying", "pose"].attrs
    assert lying["upright_turned"] and lying["upright_tilt_deg"] > 75
    # lying along +X, it drew intake's warning about the configured up axis; the turn says that is settled
    assert "the configured up axis +Y spans" in caplog.text and "settles the warning above" in caplog.text
    assert np.array(json.loads(lying["upright_axis_json"])) @ [1.0, 0.0, 0.0] > 0.9
    stood = body_axis(art["lying", "pose"]["vertices"], art["lying", "pose"]["faces"], PoseLandmarker(MODEL), 8)
    assert stood["tilt_deg"] < 15, stood
    assert np.allclose(np.c_[V0 @ lay.T, np.ones(len(V0))] @ art["lying", "pose"]["transform"].T,
                       np.c_[art["lying", "pose"]["vertices"], np.ones(len(V0))])
    standing = art["standing", "pose"].attrs
    assert not standing["upright_turned"] and standing["upright_tilt_deg"] < 20
    assert np.array_equal(art["standing", "pose"]["vertices"], art["standing", "off"]["vertices"])
    write_off(tmp_path / "creature.off", *read_mesh(REPO / "data" / "toy" / "creature_A.off"))
    intake_stage.run({"mesh": tmp_path / "creature.off"}, tmp_path / "creature.h5", {**params, "upright": "pose"},
                     Context())
    creature = read_artifact(tmp_path / "creature.h5", "intake").attrs
    assert not creature["upright_turned"] and json.loads(creature["upright_axis_json"]) is None


def test_appended_columns_decide_the_matches_where_the_descriptors_cannot():
    """A = B = the toy creature under identical views, every patch descriptor the same: only the appended
    block (a distinct code per patch, the same on both sides) can pair each patch with itself."""
    from nssm.data.intake import intake_mesh
    from nssm.data.meshio import read_mesh
    from nssm.matching.matches import lift_matches
    from nssm.views.features import embedded_features
    from nssm.views.render import render_views

    V0, F0 = read_mesh(REPO / "data" / "toy" / "creature_A.off")
    mesh = intake_mesh(V0, F0, "toy", section_defaults("intake"))
    render = {**section_defaults("render_views"), "n_yaw": 2, "n_roll": 1, "resolution": 112}
    views = render_views(mesh.vertices, mesh.faces, render, progress=False)
    views.update(resolution=112, yfov_deg=render["yfov_deg"], camera_distance=render["camera_distance"], n_yaw=2)
    feats = embedded_features(mesh.vertices, mesh.faces, views, FEATURES, progress=False)
    feats["match"] = np.ones_like(feats["match"])
    feats["patch_size"] = FEATURES["patch_size"]
    v, gh, gw, _ = feats["match"].shape
    codes = np.tile(np.eye(gh * gw, dtype=np.float32).reshape(1, gh, gw, gh * gw), (v, 1, 1, 1))
    args = ((mesh.vertices, mesh.faces), (mesh.vertices, mesh.faces), views, views, feats, feats, 0, "coverage", 0.05)
    plain = lift_matches(*args, progress=False)
    coded = lift_matches(*args, progress=False, extra_a=codes, extra_b=codes)
    same = (plain["src_face"] == plain["tgt_face"]).mean()
    assert same < 0.2  # one descriptor for every patch: argmax picks the first, whatever the patch
    assert np.array_equal(coded["src_face"], coded["tgt_face"]) and coded["mutual"].all()


def test_the_toy_creatures_are_not_people():
    """The pose model scores single views of the toy creatures as people now and then; the median over the
    views keeps their landmarks out (the toy pair maps on geometry alone, as before landmarks existed)."""
    pytest.importorskip("ai_edge_litert")
    if not MODEL.is_file():
        pytest.skip(f"{MODEL} not found (python scripts/fetch_pose_model.py)")
    from nssm.data.intake import intake_mesh
    from nssm.data.meshio import read_mesh
    from nssm.views.pose import PoseLandmarker, shape_landmarks
    from nssm.views.render import render_views

    render = {**section_defaults("render_views"), "n_yaw": 10}
    model = PoseLandmarker(MODEL)
    for name in ("creature_A", "creature_B"):
        V0, F0 = read_mesh(REPO / "data" / "toy" / f"{name}.off")
        mesh = intake_mesh(V0, F0, name, section_defaults("intake"))
        views = render_views(mesh.vertices, mesh.faces, render, progress=False)
        views.update(resolution=render["resolution"], yfov_deg=render["yfov_deg"],
                     camera_distance=render["camera_distance"], n_roll=render["n_roll"])
        found = shape_landmarks(mesh.vertices, mesh.faces, views, model, FEATURES, progress=False)
        assert found["median_score"] < FEATURES["landmark_min_median_score"], name


def bent_capsule(gap: float):
    """A closed capsule 5 long and 0.2 thick bent into a ring whose two tips are ``gap`` apart in space and the
    capsule's length apart along the surface; also the unbent vertices (the axis is their z)."""
    import trimesh

    m = trimesh.creation.capsule(height=5.0, radius=0.1, count=[32, 32])
    V, F = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=0.08)  # bending needs short edges
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    z = V[:, 2] - V[:, 2].min()
    R = (z.max() + gap) / (2 * np.pi)
    theta = z / R
    return np.c_[(R + V[:, 0]) * np.cos(theta), (R + V[:, 0]) * np.sin(theta), V[:, 1]], F, V


@pytest.mark.parametrize("gap, expected", [(0.03, [True, True, False]), (0.5, [False, False, False])])
def test_landmarks_where_the_body_touches_itself_are_flagged(gap, expected):
    from nssm.views.pose import touching_landmarks

    V, F, unbent = bent_capsule(gap)
    tips_and_middle = [int(np.argmax(unbent[:, 2])), int(np.argmin(unbent[:, 2])), int(np.argmin(np.abs(unbent[:, 2])))]
    faces = np.array([int(np.flatnonzero((F == v).any(axis=1))[0]) for v in tips_and_middle])
    bary = np.array([(F[f] == v).astype(float) for f, v in zip(faces, tips_and_middle)])
    # a landmark not found (-1) is never flagged
    flags = touching_landmarks(V, F, np.r_[faces, -1], np.r_[bary, np.full((1, 3), np.nan)])
    assert flags.tolist() == expected + [False]


def test_a_limb_landmark_on_the_other_sides_limb_is_flagged():
    """A capsule 5 long: the left ankle and heel at one tip, the right ones at the other. A right foot tip placed
    at the left tip is flagged, a left one there is not; a left index finger at the right tip (near the right
    wrist) flags it and its left wrist; a landmark that is not a candidate is never flagged."""
    import trimesh

    m = trimesh.creation.capsule(height=5.0, radius=0.1, count=[32, 32])
    V, F = np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
    tips = {"left": int(np.argmin(V[:, 2])), "right": int(np.argmax(V[:, 2]))}
    names = [LANDMARK_NAMES[k] for k in USED]
    face, bary = np.full(len(USED), -1), np.full((len(USED), 3), np.nan)

    def put(name, tip):
        f = int(np.flatnonzero((F == tips[tip]).any(axis=1))[0])
        face[names.index(name)] = f
        bary[names.index(name)] = (F[f] == tips[tip]).astype(float)

    for side in ("left", "right"):
        put(f"{side}_ankle", side)
        put(f"{side}_heel", side)
        put(f"{side}_wrist", side)
    put("right_foot_index", "left")
    put("left_foot_index", "left")
    put("left_index", "right")
    put("right_index", "right")
    candidates = face >= 0
    crossed = crossed_landmarks(V, F, face, bary, candidates)
    assert sorted(names[k] for k in np.flatnonzero(crossed)) == ["left_index", "left_wrist", "right_foot_index"]
    candidates[names.index("right_foot_index")] = False
    assert not crossed_landmarks(V, F, face, bary, candidates)[names.index("right_foot_index")]


@pytest.mark.parametrize("n_wide, margin", [(7, 2.0), (5, 1.25)])
def test_wide_crops_are_used_only_where_they_find_enough_landmarks(monkeypatch, n_wide, margin):
    """A stand-in for the model that sees nothing in crops 1.25 times the silhouette and ``n_wide`` landmarks,
    the same in every view, in crops twice as wide: the wide result is kept with 7 usable landmarks, not with 5
    (landmark_wide_min_usable 6); a shape with three usable landmarks is never read wide."""
    import nssm.views.pose as pose
    from conftest import icosphere

    V, F = icosphere(2)
    reads = []

    def fake_view_lifts(V, F, views, v, landmarker, params, quarter_turns, margin=1.25):
        reads.append(margin)
        n = n_wide if margin > 1.25 else n_upright
        return (1.0 if n else 0.1), {s: (s, np.eye(3)[0], V[F[s, 0]], 1.0) for s in range(n)}

    monkeypatch.setattr(pose, "_view_lifts", fake_view_lifts)
    views = {"n_roll": 10, "roll_index": np.full(6, 5)}  # six upright views
    params = {**FEATURES, "landmark_turns": False, "landmark_wide_margin": 2.0, "landmark_wide_min_usable": 6}
    n_upright = 0
    found = pose.shape_landmarks(V, F, views, None, params, progress=False)
    assert found["margin"] == margin and pose.n_usable(found, params) == (n_wide if margin > 1.25 else 0)
    reads.clear()
    n_upright = 3
    found = pose.shape_landmarks(V, F, views, None, params, progress=False)
    assert found["margin"] == 1.25 and pose.n_usable(found, params) == 3 and set(reads) == {1.25}
