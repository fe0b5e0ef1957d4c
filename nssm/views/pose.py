"""Semantic body landmarks from the rendered views: MediaPipe's pose landmark model (BlazePose GHUM full).

The one visual model whose weights install from a package registry: the ``.tflite`` file ships inside
PyPI's ``mediapipe==0.10.14`` wheel (Apache 2.0), ``scripts/fetch_pose_model.py`` extracts it at setup and
Google's ``ai-edge-litert`` runs it (mediapipe itself is not installed: it pins protobuf < 5 and pulls jax).
It finds shoulders, elbows, wrists, hips, knees, ankles and the face of a person, left told from right,
and it does so on grey renders of a gorilla as well as of a human (TOSCA's non-isometric pairs).

Per shape (:func:`shape_landmarks`): the model is run on the near-upright views, each cropped to the
silhouette's bounding square (the crop MediaPipe's own detector would give an upright figure); every
landmark the model calls visible is lifted to the surface through the face-id buffer, and the landmark is
the weighted medoid of its lifts over the views (a view that swaps left and right is outvoted). Its
confidence is the weighted share of lifts within ``agree_radius`` of the medoid.
A person lying down lies across every view of the yaw circle; the model reads each crop turned by a
quarter turn too, and each view keeps the turn the other views agree with (:func:`choose_turns`).

What the pipeline uses (:func:`landmark_proximity`): per vertex, a Gaussian of the geodesic distance to each
landmark, a descriptor that says "near the left wrist" on both shapes of a pair however differently they
are built. lift-matches and align append it to the geometric descriptors, for the landmarks confident on
both shapes (:func:`shared_columns`).
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np

from nssm.errors import NssmError

log = logging.getLogger(__name__)

# BlazePose's 33 landmarks; those used (the eyes and mouth crowd the nose, the pinkies and thumbs the index
# fingers: they would weigh the head and the hands several times over)
LANDMARK_NAMES = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
    "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
    "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
    "right_ankle", "left_heel", "right_heel", "left_foot_index", "right_foot_index",
)
USED = (0, 7, 8, 11, 12, 13, 14, 15, 16, 19, 20, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32)
INPUT_SIZE = 256
CROP_MARGIN = 1.25  # the crop: the silhouette's bounding square scaled by this (landmark_wide_margin: wider)
# fewer usable landmarks than this (the cones need three): a shape is read again with wider crops
TOO_FEW = 3


class PoseError(NssmError):
    """The pose landmark model cannot be loaded or run."""


def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-np.asarray(x, np.float64)))


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class PoseLandmarker:
    """The landmark model on one image: :meth:`detect` gives BlazePose's 33 landmarks in pixels."""

    def __init__(self, model_path, threads: int = 1, key: str = "vit_features.landmarks"):
        path = Path(model_path)
        if not path.is_file():
            raise PoseError(f"{path}: pose landmark model not found; run `python scripts/fetch_pose_model.py` "
                            f"(make setup does), or set {key}: off")
        try:
            from ai_edge_litert.interpreter import Interpreter
        except ImportError as exc:
            raise PoseError("the pose landmark model needs ai-edge-litert (envs/requirements.txt; make setup "
                            f"installs it), or set {key}: off") from exc
        self.path, self.sha256 = path, file_sha256(path)
        self.interpreter = Interpreter(model_path=str(path), num_threads=int(threads))
        self.interpreter.allocate_tensors()
        inp = self.interpreter.get_input_details()[0]
        if tuple(inp["shape"]) != (1, INPUT_SIZE, INPUT_SIZE, 3):
            raise PoseError(f"{path}: input {tuple(inp['shape'])}, expected (1, {INPUT_SIZE}, {INPUT_SIZE}, 3): "
                            "not BlazePose's landmark model")
        self._input = inp["index"]
        outputs = {tuple(d["shape"]): d["index"] for d in self.interpreter.get_output_details()}
        if (1, 195) not in outputs or (1, 1) not in outputs:
            raise PoseError(f"{path}: outputs {sorted(outputs)} lack (1, 195) landmarks and (1, 1) presence")
        self._landmarks, self._score = outputs[(1, 195)], outputs[(1, 1)]

    def detect(self, rgb: np.ndarray, foreground: np.ndarray, margin: float = CROP_MARGIN, quarter_turns: int = 0):
        """``rgb (h,w,3) uint8`` and its ``foreground (h,w) bool`` -> ``(pixels (33,2) x right / y down,
        visibility (33,), presence (33,), pose score)``, probabilities in [0,1]; None without foreground.

        The crop is the silhouette's bounding square scaled by ``margin``, resampled bilinearly to 256 px, and
        turned by ``quarter_turns`` x 90 degrees: the model finds a person lying in the image only in a crop that
        stands them up."""
        from PIL import Image

        rows, cols = np.nonzero(foreground)
        if len(rows) == 0:
            return None
        cy, cx = (rows.min() + rows.max() + 1) / 2.0, (cols.min() + cols.max() + 1) / 2.0
        side = max(rows.max() - rows.min() + 1, cols.max() - cols.min() + 1) * margin
        x0, y0 = cx - side / 2.0, cy - side / 2.0
        image = Image.fromarray(np.ascontiguousarray(rgb))
        scale = side / INPUT_SIZE
        if quarter_turns % 4 == 0:  # EXTENT, as before turns existed: upright crops stay bit-identical
            crop = image.transform((INPUT_SIZE, INPUT_SIZE), Image.Transform.EXTENT, (x0, y0, x0 + side, y0 + side),
                                   Image.Resampling.BILINEAR)
            to_image = None
        else:
            angle = 0.5 * np.pi * (quarter_turns % 4)
            turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
            # image point = centre + turn (scale q - side/2) for the crop's pixel q
            to_image = scale * turn
            offset = np.array([cx, cy]) - turn @ np.array([side / 2.0, side / 2.0])
            crop = image.transform((INPUT_SIZE, INPUT_SIZE), Image.Transform.AFFINE,
                                   (to_image[0, 0], to_image[0, 1], offset[0], to_image[1, 0], to_image[1, 1], offset[1]),
                                   Image.Resampling.BILINEAR)
        self.interpreter.set_tensor(self._input, (np.asarray(crop, np.float32) / 255.0)[None])
        self.interpreter.invoke()
        raw = self.interpreter.get_tensor(self._landmarks).reshape(39, 5)[:33].astype(np.float64)
        score = float(self.interpreter.get_tensor(self._score).ravel()[0])
        if to_image is None:
            pixels = raw[:, :2] * scale + np.array([x0, y0])
        else:
            pixels = raw[:, :2] @ to_image.T + offset
        return pixels, _sigmoid(raw[:, 3]), _sigmoid(raw[:, 4]), score


def _snap_to_foreground(pixel, face_id, radius: int):
    """The pixel centre nearest ``pixel`` whose face id is set, within ``radius`` pixels (None if none)."""
    h, w = face_id.shape
    c, r = int(np.floor(pixel[0])), int(np.floor(pixel[1]))
    r0, r1, c0, c1 = max(r - radius, 0), min(r + radius + 1, h), max(c - radius, 0), min(c + radius + 1, w)
    if r0 >= r1 or c0 >= c1:
        return None
    rr, cc = np.nonzero(face_id[r0:r1, c0:c1] >= 0)
    if len(rr) == 0:
        return None
    d = (rr + r0 + 0.5 - pixel[1]) ** 2 + (cc + c0 + 0.5 - pixel[0]) ** 2
    k = int(np.argmin(d))
    return np.array([cc[k] + c0 + 0.5, rr[k] + r0 + 0.5])


def weighted_medoid(points: np.ndarray, weights: np.ndarray) -> int:
    """Index of the point with the least weighted sum of distances to all points."""
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    return int(np.argmin(d @ weights))


def _view_lifts(V, F, views: dict, v: int, landmarker: PoseLandmarker, params: dict, quarter_turns: int,
                margin: float = CROP_MARGIN):
    """One view's detection: ``(pose score, {slot: (face, bary, xyz, weight)})``; the dict is empty where the
    model sees no foreground or scores the view below ``landmark_min_score``."""
    from nssm.views.render import lift_pixels

    face_id = np.asarray(views["face_id"][v])
    found = landmarker.detect(views["rgb"][v], face_id >= 0, margin=margin, quarter_turns=quarter_turns)
    if found is None:
        return 0.0, {}
    pixels, visibility, presence, score = found
    if score < params["landmark_min_score"]:
        return score, {}
    resolution = int(views["resolution"])
    slots, snapped = [], []
    for slot, k in enumerate(USED):
        if visibility[k] < params["landmark_min_visibility"]:
            continue
        pixel = _snap_to_foreground(pixels[k], face_id, radius=max(2, resolution // 64))
        if pixel is not None:
            slots.append(slot)
            snapped.append(pixel)
    lifts = {}
    if slots:
        faces, barys = lift_pixels(V, F, views["rotation"][v], face_id, np.array(snapped), resolution,
                                   views["yfov_deg"], views["camera_distance"])
        for slot, face, bary in zip(slots, faces, barys):
            if face >= 0:
                k = USED[slot]
                xyz = np.einsum("j,jd->d", bary, V[F[face]])
                lifts[slot] = (int(face), bary, xyz, float(visibility[k] * presence[k]))
    return score, lifts


def choose_turns(candidates: list, radius: float, rounds: int = 2) -> list:
    """Per view, the crop turn whose lifts agree best with the other views': ``candidates[v][t]`` is view v's
    lifts under turn t (a dict as :func:`_view_lifts` gives); returns one turn per view (0 on ties).

    Two views' lifts agree on a landmark both have within ``radius``. The first round counts, for each
    candidate, the landmarks on which it agrees with the best-agreeing turn of every other view; later rounds
    compare with the other views' chosen turns only. A wrong turn's landmarks scatter over the body, the right
    turns' fall together, so the right ones gather the most agreement."""
    n, n_turns = len(candidates), max((len(c) for c in candidates), default=0)
    xyz = np.full((n, n_turns, len(USED), 3), np.nan)
    for v, reads in enumerate(candidates):
        for t, lifts in enumerate(reads):
            for slot, lift in lifts.items():
                xyz[v, t, slot] = lift[2]
    squared = sum((xyz[:, :, None, None, :, c] - xyz[None, None, :, :, :, c]) ** 2 for c in range(3))
    agree = (np.sqrt(squared) <= radius).sum(axis=-1)  # [v, t, w, u]; NaN (a landmark missing) never agrees
    agree[np.arange(n), :, np.arange(n), :] = 0  # a view does not vote for itself
    chosen = agree.max(axis=3).sum(axis=2).argmax(axis=1)
    for _ in range(rounds - 1):
        chosen = agree[:, :, np.arange(n), chosen].sum(axis=2).argmax(axis=1)
    return [int(t) for t in chosen]


def _landmarks_from_lifts(per_view: list, sqrt_area: float, agree_radius: float) -> dict:
    """The weighted medoid of each landmark's lifts over the views and its confidence (see
    :func:`shape_landmarks`)."""
    K = len(USED)
    out = {"face": np.full(K, -1, np.int64), "bary": np.full((K, 3), np.nan), "xyz": np.full((K, 3), np.nan),
           "confidence": np.zeros(K), "n_lifts": np.zeros(K, np.int64)}
    for slot in range(K):
        samples = [lifts[slot] for lifts in per_view if slot in lifts]
        if not samples:
            continue
        xyz = np.array([s[2] for s in samples])
        w = np.array([s[3] for s in samples])
        m = weighted_medoid(xyz, w)
        near = np.linalg.norm(xyz - xyz[m], axis=1) <= agree_radius * sqrt_area
        out["face"][slot], out["bary"][slot], out["xyz"][slot] = samples[m][0], samples[m][1], xyz[m]
        out["confidence"][slot] = float(w[near].sum() / w.sum()) * min(1.0, len(samples) / 3.0)
        out["n_lifts"][slot] = len(samples)
    return out


def usable_landmarks(found: dict, params: dict) -> np.ndarray:
    """``(K,) bool``: the landmarks of :func:`shape_landmarks`' result that pass the person gate
    (``landmark_min_median_score``) and the confidence floor (``landmark_min_confidence``)."""
    person = found["median_score"] >= params["landmark_min_median_score"]
    return (np.asarray(found["confidence"]) >= params["landmark_min_confidence"]) & person


def n_usable(found: dict, params: dict) -> int:
    return int(usable_landmarks(found, params).sum())


def shape_landmarks(V, F, views: dict, landmarker: PoseLandmarker, params: dict, progress: bool = True) -> dict:
    """Body landmarks of one shape from its render-views arrays (see the module docstring).

    ``params``: ``landmark_max_roll_deg`` (views used: the yaw x roll grid's rolls within this of upright),
    ``landmark_min_score`` (a view counts when the pose score is at least this), ``landmark_min_visibility``,
    ``landmark_agree_radius`` (in sqrt(area) units), ``landmark_turns`` (see below). Returns ``face (K,) int64``
    (-1 where no view saw it), ``bary (K,3)``, ``xyz (K,3)``, ``confidence (K,)``, ``n_lifts (K,) int64`` for
    the :data:`USED` landmarks, ``n_views`` / ``n_views_posed`` (views run / with a pose score above the
    minimum), ``median_score``, the median pose score over the views run (a person: 0.97-1.0 on FAUST and
    TOSCA's humans and gorillas; 0.0-0.74 on SHREC'07's glasses, airplane, hand, plier, bird, teddy, fish and
    armadillo and on the toy creatures, whose single views can still score high), and ``n_turned``.

    With ``landmark_turns`` on, the model also reads every crop turned by 90, 180 and 270 degrees, each view
    keeps the turn :func:`choose_turns` picks, and that result replaces the upright one where it has more usable
    landmarks (:func:`n_usable`). Why: a person lying down (TOSCA's woman_06) lies across every view of the yaw
    circle; the model, given her sideways, scores most views 0.9-1.0 yet puts the landmarks 0.2-0.5 sqrt(area)
    off, and none reaches the confidence floor; stood up by the right turn, the same views put them 0.05-0.15
    off. Of 45 FAUST, SHREC'19 and TOSCA shapes, 41 keep their upright result. ``n_turned``: views whose chosen
    turn is not 0 (0 where the upright result was kept).

    With ``landmark_wide_margin`` set, a shape left with fewer than :data:`TOO_FEW` usable landmarks is read again
    with crops that many times its silhouette's bounding square (turned too, as above), and that result is used
    where it has at least ``landmark_wide_min_usable`` usable landmarks and more than before (``margin``: the crop
    margin used). Why: TOSCA's gorilla_04 sits with its hands over its head; in crops 1.25 times its silhouette
    the model scores the views 0.27 in the median (no person), in crops twice as wide 1.0, with 7 landmarks
    usable. The floor keeps SHREC'07's non-human shapes out: wide crops make a hand (184) a person with 5 usable
    landmarks, two fish 3 and 2.
    """
    from tqdm import tqdm

    from nssm.geometry.triangles import face_areas

    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    n_roll = int(views["n_roll"])
    rolls = -90.0 + 180.0 * np.arange(n_roll) / n_roll
    roll_index = np.asarray(views["roll_index"])
    upright = np.flatnonzero((roll_index >= 0)
                             & (np.abs(rolls[np.clip(roll_index, 0, n_roll - 1)]) <= params["landmark_max_roll_deg"]))
    sqrt_area = float(np.sqrt(face_areas(V, F).sum()))
    agree = params["landmark_agree_radius"]

    def result(per_view, margin):
        out = _landmarks_from_lifts([lifts for _, lifts in per_view], sqrt_area, agree)
        scores = [score for score, _ in per_view]
        out["n_views"], out["n_views_posed"] = int(len(upright)), int(sum(score >= params["landmark_min_score"]
                                                                        for score, _ in per_view))
        out["median_score"] = float(np.median(scores)) if scores else 0.0
        out["n_turned"], out["margin"] = 0, float(margin)
        return out

    def read(margin, desc):
        """The landmarks from crops ``margin`` times the silhouette: upright, or with each view's turn chosen by
        :func:`choose_turns` where that gives more usable ones."""
        reads = [[_view_lifts(V, F, views, v, landmarker, params, 0, margin)]
                 for v in tqdm(upright, desc=desc, unit="view", disable=not progress)]
        out = result([r[0] for r in reads], margin)
        if not params["landmark_turns"] or not len(upright):
            return out
        for r, v in zip(reads, tqdm(upright, desc=f"{desc}, turned", unit="view", disable=not progress)):
            r += [_view_lifts(V, F, views, v, landmarker, params, t, margin) for t in (1, 2, 3)]
        turns = choose_turns([[lifts for _, lifts in r] for r in reads], agree * sqrt_area)
        turned = result([r[t] for r, t in zip(reads, turns)], margin)
        turned["n_turned"] = int(np.count_nonzero(turns))
        log.info("landmarks (crops %.2g times the silhouette): %d usable upright, %d turned (%d of %d views turned)",
                 margin, n_usable(out, params), n_usable(turned, params), turned["n_turned"], len(upright))
        return turned if n_usable(turned, params) > n_usable(out, params) else out

    best = read(CROP_MARGIN, "pose landmarks")
    wide = params["landmark_wide_margin"]
    if wide and len(upright) and n_usable(best, params) < TOO_FEW:
        widened = read(wide, "pose landmarks, wide crops")
        if n_usable(widened, params) >= params["landmark_wide_min_usable"] and n_usable(widened, params) > n_usable(best, params):
            best = widened
    return best


def landmark_fields(V, F, views: dict, params: dict, threads: int, root) -> dict:
    """What vit-features stores of a shape's body landmarks: :func:`shape_landmarks`, the person gate
    (``landmark_min_median_score``), the usable ones (``landmark_min_confidence``) and their proximity fields per
    vertex and per patch; empty ones with ``vit_features.landmarks: off`` (and with ``auto`` where the model or its
    runtime is missing)."""
    from nssm.views.features import patch_vertex_field

    rule, model_path = resolve_landmarks(params, root)
    gh, gw = (int(views["resolution"]) // int(params["patch_size"]),) * 2
    if rule == "off":
        empty = no_landmark_arrays(len(V), len(views["face_id"]), gh, gw)
        return {"rule": rule, "sha256": "", "n_views": 0, "n_views_posed": 0, "median_score": 0.0, "n_turned": 0,
                "margin": 0.0, "crossed": np.zeros(len(USED), bool),
                "face": empty["landmark_face"], "bary": empty["landmark_bary"],
                "confidence": empty["landmark_confidence"], "n_lifts": empty["landmark_lifts"],
                "usable": empty["landmark_usable"], "vertex": empty["vertex_landmark"], "patch": empty["patch_landmark"]}
    landmarker = PoseLandmarker(model_path, threads=threads)
    found = shape_landmarks(V, F, views, landmarker, params)
    usable = usable_landmarks(found, params)
    if found["median_score"] < params["landmark_min_median_score"]:
        log.info("landmarks: median pose score %.2f < %.2f over %d views: not a person, no landmark used",
                 found["median_score"], params["landmark_min_median_score"], found["n_views"])
    crossed = np.zeros(len(USED), bool)
    if params["landmark_side_check"]:
        crossed = crossed_landmarks(V, F, found["face"], found["bary"], usable)
        if crossed.any():
            log.info("landmarks on the other side's limb, not used: %s", landmark_names_json(np.flatnonzero(crossed)))
        usable &= ~crossed
    vertex = landmark_proximity(V, F, np.where(usable, found["face"], -1), found["bary"], params["landmark_sigma"])
    patch = patch_vertex_field(V, F, views, vertex, int(params["patch_size"]))
    return {"rule": rule, "sha256": landmarker.sha256, "n_views": found["n_views"],
            "n_views_posed": found["n_views_posed"], "median_score": found["median_score"],
            "n_turned": found["n_turned"], "margin": found["margin"], "crossed": crossed, "face": found["face"],
            "bary": found["bary"],
            "confidence": found["confidence"], "n_lifts": found["n_lifts"], "usable": usable, "vertex": vertex,
            "patch": patch}


def landmark_proximity(V, F, face: np.ndarray, bary: np.ndarray, sigma: float) -> np.ndarray:
    """``(n, K) float32``: ``exp(-d^2 / (2 (sigma sqrt(area))^2))`` of each vertex's geodesic distance d to
    each landmark (heat method, potpourri3d; from the landmark's nearest corner); 0 for landmarks not found."""
    import potpourri3d as pp3d

    from nssm.geometry.triangles import face_areas

    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    out = np.zeros((len(V), len(face)), np.float32)
    if not (face >= 0).any():
        return out
    scale = sigma * float(np.sqrt(face_areas(V, F).sum()))
    solver = pp3d.MeshHeatMethodDistanceSolver(V, F)
    for k in np.flatnonzero(face >= 0):
        source = int(F[face[k], int(np.argmax(bary[k]))])
        d = solver.compute_distance(source)
        out[:, k] = np.exp(-0.5 * (d / scale) ** 2)
    return out


def touching_landmarks(V, F, face: np.ndarray, bary: np.ndarray, radius: float = 0.04,
                       min_ratio: float = 4.0) -> np.ndarray:
    """``(K,) bool``: the found landmarks where the body touches itself: some surface point within ``radius``
    sqrt(area) of the landmark in space lies more than ``min_ratio`` times as far along the surface.

    Why: where two parts touch (TOSCA woman_05 clasps her hands) the image position is right but the lift
    through the face ids can land on the other part, and the landmark is then a body length off along the
    surface (0.89 sqrt(area) for woman_05's right wrist). Feet or arms merely near each other are farther
    apart than ``radius``."""
    from scipy.spatial import cKDTree

    from nssm.geometry.geodesics import GeodesicSolver
    from nssm.geometry.triangles import face_areas

    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    out = np.zeros(len(face), bool)
    found = np.flatnonzero(np.asarray(face) >= 0)
    if not len(found):
        return out
    sqrt_area = float(np.sqrt(face_areas(V, F).sum()))
    tree, solver = cKDTree(V), GeodesicSolver(V, F)
    for k in found:
        v = int(F[face[k], int(np.argmax(bary[k]))])
        near = tree.query_ball_point(V[v], radius * sqrt_area)
        out[k] = solver.field(v)[near].max() > min_ratio * radius * sqrt_area
    return out


# Landmarks of one limb end, per side: a landmark of a side lies near its siblings of that side
LIMB_GROUPS = (("ankle", "heel", "foot_index"), ("wrist", "index"))


def crossed_landmarks(V, F, face: np.ndarray, bary: np.ndarray, candidates: np.ndarray, far: float = 0.3,
                      near_ratio: float = 0.5) -> np.ndarray:
    """``(K,) bool``: the ``candidates`` that sit on the other side's limb: more than ``far`` sqrt(area) along the
    surface from every found sibling of their side (:data:`LIMB_GROUPS`) and within ``near_ratio`` of that of
    a sibling of the other side. In a group of two (wrist, index) the sibling is flagged too: which of the two
    crossed cannot be told.

    Why: where feet or hands lie together the model can name both for one (TOSCA's woman_06, lying with her
    feet together: both foot tips on one foot, 1.4 sqrt(area) from the other's true place; man_04's left index
    finger on his right hand, 1.0 off), and a cone or match on the wrong limb drags the map across the body.
    """
    from nssm.geometry.geodesics import GeodesicSolver
    from nssm.geometry.triangles import face_areas

    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    names = [LANDMARK_NAMES[u] for u in USED]
    found = {s: int(F[face[s], int(np.argmax(bary[s]))]) for s in range(len(USED)) if face[s] >= 0}
    out = np.zeros(len(USED), bool)
    candidates = np.asarray(candidates, bool)
    checked = [names.index(f"{side}_{part}") for group in LIMB_GROUPS for part in group for side in ("left", "right")]
    if not any(candidates[s] and s in found for s in checked):
        return out
    sqrt_area = float(np.sqrt(face_areas(V, F).sum()))
    solver = GeodesicSolver(V, F)
    for group in LIMB_GROUPS:
        for side, other in (("left", "right"), ("right", "left")):
            for part in group:
                s = names.index(f"{side}_{part}")
                if not candidates[s] or s not in found:
                    continue
                same = [names.index(f"{side}_{p}") for p in group if p != part]
                same = [t for t in same if t in found]
                opposite = [t for t in (names.index(f"{other}_{p}") for p in group) if t in found]
                if not same or not opposite:
                    continue
                d = solver.field(found[s])
                to_same = min(d[found[t]] for t in same)
                if to_same > far * sqrt_area and min(d[found[t]] for t in opposite) < near_ratio * to_same:
                    out[s] = True
                    if len(group) == 2:
                        out[same] = True
    return out


def landmark_block(proximity: np.ndarray, columns: np.ndarray, weight: float) -> np.ndarray:
    """``weight`` times the rows of ``proximity[..., columns]`` scaled to unit length (zero rows stay zero)."""
    block = np.asarray(proximity, np.float32)[..., columns]
    norm = np.linalg.norm(block, axis=-1, keepdims=True)
    return (weight * block / np.maximum(norm, 1e-6)).astype(np.float32)


def resolve_landmarks(params: dict, root=None, what: str = "landmarks") -> tuple[str, Path]:
    """``(pose | off, model path)`` of ``vit_features.landmarks``: ``auto`` is pose when the model file exists
    and ai-edge-litert imports, else off (logged, naming ``what``: the maps then rest on geometry alone);
    ``pose`` insists."""
    rule = params["landmarks"]
    path = Path(params["landmark_model_path"])
    if root is not None and not path.is_absolute():
        path = Path(root) / path
    if rule != "auto":
        return rule, path
    import importlib.util

    if not path.is_file():
        log.warning("%s auto -> off: %s not found (python scripts/fetch_pose_model.py fetches it)", what, path)
        return "off", path
    if importlib.util.find_spec("ai_edge_litert") is None:
        log.warning("%s auto -> off: ai-edge-litert is not installed (envs/requirements.txt)", what)
        return "off", path
    log.info("%s auto -> pose (%s)", what, path)
    return "pose", path


# the body's axis for intake.upright: from the mean of the head and shoulder landmarks found down to the mean of
# the hip, knee and foot ones (a standing person's, FAUST's or TOSCA's, is within 11 degrees of up)
AXIS_TOP = ("nose", "left_ear", "right_ear", "left_shoulder", "right_shoulder")
AXIS_MIN_END = 2
AXIS_BOTTOM = ("left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel",
               "right_heel")


def body_axis(V, F, landmarker: PoseLandmarker, n_yaw: int, min_usable: int = 10) -> dict:
    """Which way a person's head points: the pose model on ``n_yaw`` roll-0 views of the normalised mesh
    (render_views' defaults otherwise), read as :func:`shape_landmarks` reads a shape (crop turns included, so a
    person lying down is found), with vit_features' landmark thresholds at their defaults. Returns ``axis (3,)``
    (unit, from the bottom landmarks' mean to the top ones'), ``tilt_deg`` (its angle from +Y), ``median_score``,
    ``n_usable`` and ``n_top`` / ``n_bottom`` (usable landmarks, of each end). The axis is None (tilt NaN) unless
    the model sees a person with at least ``min_usable`` usable landmarks, and :data:`AXIS_MIN_END` at each end: a
    toy creature laid on its side passes the person gate with 3 or 4 usable (at most 1 at the head), TOSCA's lying
    women 12-16, and the 24 TOSCA shapes, 20 FAUST and 11 SHREC'19 scans probed 8-21."""
    from nssm.config import section_defaults
    from nssm.views.render import render_views

    params = section_defaults("vit_features")
    render = {**section_defaults("render_views"), "n_yaw": int(n_yaw), "n_roll": 2}  # rolls -90 and 0
    views = render_views(V, F, render, progress=False)
    views.update(n_roll=2, resolution=render["resolution"], yfov_deg=render["yfov_deg"],
                 camera_distance=render["camera_distance"])
    found = shape_landmarks(V, F, views, landmarker, params, progress=False)
    usable = usable_landmarks(found, params)
    names = [LANDMARK_NAMES[k] for k in USED]
    top = [names.index(n) for n in AXIS_TOP if usable[names.index(n)]]
    bottom = [names.index(n) for n in AXIS_BOTTOM if usable[names.index(n)]]
    out = {"axis": None, "tilt_deg": float("nan"), "median_score": float(found["median_score"]),
           "n_usable": int(usable.sum()), "n_top": len(top), "n_bottom": len(bottom)}
    if len(top) >= AXIS_MIN_END and len(bottom) >= AXIS_MIN_END and usable.sum() >= min_usable:
        axis = found["xyz"][top].mean(axis=0) - found["xyz"][bottom].mean(axis=0)
        if np.linalg.norm(axis) > 0:
            out["axis"] = axis / np.linalg.norm(axis)
            out["tilt_deg"] = float(np.degrees(np.arccos(np.clip(out["axis"][1], -1.0, 1.0))))
    return out


def resolve_upright(params: dict, root=None) -> tuple[str, Path]:
    """``(pose | off, model path)`` of ``intake.upright``, as :func:`resolve_landmarks` resolves
    ``vit_features.landmarks``."""
    return resolve_landmarks({"landmarks": params["upright"], "landmark_model_path": params["upright_model_path"]},
                             root, what="upright")


def shared_columns(feats_a: dict, feats_b: dict) -> np.ndarray:
    """The landmark columns two vit-features artifacts may compare: usable on both (none where either
    artifact has no landmarks)."""
    if "landmark_usable" not in feats_a or "landmark_usable" not in feats_b:
        return np.zeros(0, np.int64)
    return np.flatnonzero(np.asarray(feats_a["landmark_usable"], bool) & np.asarray(feats_b["landmark_usable"], bool))


def cone_landmark_pairs(feats_a: dict, feats_b: dict, mesh_a: dict, mesh_b: dict):
    """``((faces_a, faces_b, confidence) or None, columns)`` of the body landmarks usable on both shapes and
    touching no other part on either (:func:`touching_landmarks`: a cone must not sit where the lift may have
    landed on the wrong limb); the confidence of a pair is the lower of its two. ``feats_*``: vit-features
    arrays (landmark_face, landmark_bary, landmark_confidence, landmark_usable); ``mesh_*``: vertices, faces."""
    columns = shared_columns(feats_a, feats_b)
    if len(columns):
        touching = np.zeros(len(feats_a["landmark_face"]), bool)
        for feats, mesh in ((feats_a, mesh_a), (feats_b, mesh_b)):
            touching |= touching_landmarks(mesh["vertices"], mesh["faces"], feats["landmark_face"],
                                           feats["landmark_bary"])
        if touching[columns].any():
            log.info("landmarks left out of the cones (touching another part): %s",
                     ", ".join(LANDMARK_NAMES[USED[c]] for c in columns[touching[columns]]))
        columns = columns[~touching[columns]]
    if not len(columns):
        return None, []
    confidence = np.minimum(feats_a["landmark_confidence"][columns], feats_b["landmark_confidence"][columns])
    return (feats_a["landmark_face"][columns], feats_b["landmark_face"][columns], confidence), [int(c) for c in columns]


def landmark_names_json(columns) -> str:
    import json

    return json.dumps([LANDMARK_NAMES[USED[int(c)]] for c in columns])


def no_landmark_arrays(n_vertices: int, n_views: int, gh: int, gw: int) -> dict:
    """The landmark datasets of a vit-features artifact without landmarks (``landmarks: off``, or a shape the
    pose model does not see as a person and nothing was found): none found, none usable, zero fields."""
    K = len(USED)
    return {"landmark_face": np.full(K, -1, np.int64), "landmark_bary": np.full((K, 3), np.nan),
            "landmark_confidence": np.zeros(K), "landmark_lifts": np.zeros(K, np.int64),
            "landmark_usable": np.zeros(K, bool), "vertex_landmark": np.zeros((n_vertices, K), np.float32),
            "patch_landmark": np.zeros((n_views, gh, gw, K), np.float16)}
