"""Alignment by view-string matching and fuzzy matches lifted to the surfaces.

Conventions (see :func:`nssm.views.render.view_rotations`): views share a yaw grid of ``n_yaw`` steps.
``shift`` s means view i of A shows the same side as view ``(i + s) mod n_yaw`` of B (same roll),
i.e. B is A rotated about +Y by ``-s`` yaw steps. Renders and features are per shape and reused
across pairs; a pair only re-indexes views.
"""

from __future__ import annotations

import logging

import numpy as np

from nssm.errors import NssmError
from nssm.geometry.rotations import rot_y
from nssm.geometry.triangles import unit_rows

log = logging.getLogger(__name__)


class MatchingError(NssmError):
    """No usable alignment or matches for a pair."""


def _unit(x: np.ndarray) -> np.ndarray:
    return unit_rows(np.asarray(x, dtype=np.float32), 1e-12)


def best_buddies(desc_a: np.ndarray, desc_b: np.ndarray) -> int:
    """Number of mutual nearest neighbours (cosine) between ``(Na,d)`` and ``(Nb,d)``."""
    if len(desc_a) == 0 or len(desc_b) == 0:
        return 0
    S = _unit(desc_a) @ _unit(desc_b).T
    ab = S.argmax(1)
    ba = S.argmax(0)
    return int((ba[ab] == np.arange(len(desc_a))).sum())


def alignment_scores(align_a: np.ndarray, fg_a: np.ndarray, align_b: np.ndarray, fg_b: np.ndarray) -> np.ndarray:
    """Score of every cyclic shift: ``score[s] = sum_i BB(A view i, B view i+s)``.

    ``align_a (n,gh,gw,d)`` descriptors of the roll-0 view of each yaw, ``fg_a (n,gh,gw)`` foreground.
    Returns ``(n,) float64``.
    """
    n = len(align_a)
    if len(align_b) != n:
        raise MatchingError(f"the two shapes were rendered on different yaw grids ({n} vs {len(align_b)} yaws)")
    fa = [align_a[i][fg_a[i]] for i in range(n)]
    fb = [align_b[i][fg_b[i]] for i in range(n)]
    counts = np.array([[best_buddies(fa[i], fb[j]) for j in range(n)] for i in range(n)], dtype=np.float64)
    return np.array([sum(counts[i, (i + s) % n] for i in range(n)) for s in range(n)])


def farthest_point_samples(points: np.ndarray, k: int) -> np.ndarray:
    """``k`` indices spread over ``points`` by farthest-point sampling, starting at the point farthest from
    the centroid. Written out because pyFM's version starts at an unseeded random point and the align
    stage must be deterministic."""
    points = np.asarray(points, dtype=np.float64)
    if k >= len(points):
        return np.arange(len(points))
    chosen = [int(np.argmax(((points - points.mean(0)) ** 2).sum(1)))]
    dist = ((points - points[chosen[0]]) ** 2).sum(1)
    for _ in range(k - 1):
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, ((points - points[chosen[-1]]) ** 2).sum(1))
    return np.array(chosen, dtype=np.int64)


def wrap_deg(angle: float) -> float:
    """An angle in degrees brought into [-180, 180)."""
    return float((angle + 180.0) % 360.0 - 180.0)


def yaw_difference_deg(a: float, b: float) -> float:
    """Unsigned angle in degrees between two yaws, in [0, 180]."""
    return abs(wrap_deg(a - b))


def surface_samples(vertices: np.ndarray, faces: np.ndarray, descriptor: np.ndarray, n_samples: int) -> dict:
    """What surface alignment compares of one shape: ``n_samples`` farthest-point vertices with their
    position about the area centroid, unit normal and descriptor row."""
    import igl

    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    if len(descriptor) != len(V):
        raise MatchingError(f"{len(descriptor)} vertex descriptors for {len(V)} vertices")
    area = igl.doublearea(V, F)
    centroid = (area[:, None] * V[F].mean(1)).sum(0) / area.sum()
    normals = igl.per_vertex_normals(V, F)
    idx = farthest_point_samples(V, n_samples)
    return {"points": V[idx] - centroid, "normals": normals[idx], "descriptor": np.asarray(descriptor, np.float64)[idx]}


def joint_best_buddies(a: dict, b: dict, yaw_deg: float, position_weight: float, normal_weight: float):
    """Mutual nearest neighbours of ``[descriptor, w_p * point, w_n * normal]`` with A turned by ``yaw_deg``
    about +Y: ``(count, rows of A, rows of B)``."""
    rot = rot_y(yaw_deg)

    def joint(s, r):
        return np.hstack([s["descriptor"], position_weight * s["points"] @ r.T,
                          normal_weight * s["normals"] @ r.T]).astype(np.float32)

    xa, xb = joint(a, rot), joint(b, np.eye(3))
    dist = (xa**2).sum(1)[:, None] + (xb**2).sum(1)[None, :] - 2.0 * xa @ xb.T
    ab, ba = dist.argmin(1), dist.argmin(0)
    mutual = np.flatnonzero(ba[ab] == np.arange(len(xa)))
    return len(mutual), mutual, ab[mutual]


def trimmed_yaw_fit(pa: np.ndarray, pb: np.ndarray, keep: float = 0.5, iterations: int = 5) -> float:
    """Yaw (degrees) of the rotation about +Y taking points ``pa`` onto ``pb`` (row-paired), refitted on the
    ``keep`` share with the smallest residuals so that mismatched limbs do not pull it."""
    weight = np.ones(len(pa))
    theta = 0.0
    for _ in range(iterations):
        ca = (weight[:, None] * pa).sum(0) / weight.sum()
        cb = (weight[:, None] * pb).sum(0) / weight.sum()
        a, b = pa - ca, pb - cb
        theta = float(np.degrees(np.arctan2((weight * (a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2])).sum(),
                                            (weight * (a[:, 0] * b[:, 0] + a[:, 2] * b[:, 2])).sum())))
        residual = np.linalg.norm(a @ rot_y(theta).T - b, axis=1)
        weight = (residual <= np.quantile(residual, keep)).astype(float)
    return theta


def surface_alignment(a: dict, b: dict, n_yaw: int, position_weight: float, normal_weight: float,
                      refine_candidates: int, refine_iterations: int = 4):
    """Alignment on the surfaces themselves rather than on views (:func:`surface_samples` of A and B).

    ``score[s]`` counts the joint best buddies (:func:`joint_best_buddies`) with A turned by the yaw
    shift s stands for (B = A rotated by -s steps). Then the ``refine_candidates`` best shifts are
    refined: fit the yaw to their best buddies (:func:`trimmed_yaw_fit`), recount, repeat; the refined
    yaw with the most best buddies wins and the shift is the grid step nearest to it.

    Why not views: intrinsic descriptors cannot tell a view from its mirror and the 2D views lose depth;
    in 3D the position and normal terms break the symmetries while the WKS term keeps torso on torso
    and hand on hand. On the 97 FAUST dev pairs this recovers the grid yaw nearest the ground truth's
    on 66 of the 69 rigidly related pairs, against 53 for the view strings
    (bench/results/faust_r_views_layouts.md, bench/results/align_surface.md).

    Returns ``(scores (n_yaw,), shift, refined yaw of B relative to A in degrees)``.
    """
    if n_yaw < 1:
        raise MatchingError(f"n_yaw must be positive, got {n_yaw}")
    step = 360.0 / n_yaw
    scores = np.array([joint_best_buddies(a, b, -s * step, position_weight, normal_weight)[0]
                       for s in range(n_yaw)], dtype=np.float64)
    shift = choose_shift(scores)
    yaw = -shift * step
    if refine_candidates > 0:
        best = None
        for candidate in np.argsort(-scores, kind="stable")[:refine_candidates]:
            t = -int(candidate) * step
            for _ in range(refine_iterations):
                count, ia, ib = joint_best_buddies(a, b, t, position_weight, normal_weight)
                if count < 3:
                    break
                t = trimmed_yaw_fit(a["points"][ia], b["points"][ib])
            count = joint_best_buddies(a, b, t, position_weight, normal_weight)[0]
            if best is None or count > best[0]:
                best = (count, t)
        yaw = best[1]
        shift = int(round(-yaw / step)) % n_yaw
    return scores, shift, wrap_deg(yaw)


def choose_shift(scores: np.ndarray) -> int:
    """The best shift; ties go to the smallest rotation (deterministic)."""
    n = len(scores)
    best = scores.max()
    candidates = [s for s in range(n) if scores[s] == best]
    return min(candidates, key=lambda s: (min(s, n - s), s))


def match_view(desc_a: np.ndarray, desc_b: np.ndarray):
    """The paper's rule on one view pair: the union of argmax A->B and argmax B->A (cosine).

    ``desc_a (Na,d)``, ``desc_b (Nb,d)`` foreground patches. Returns ``(ia (k,), ib (k,), similarity
    (k,) float32, mutual (k,) bool)``; a mutual nearest pair appears once, flagged mutual.
    """
    S = _unit(desc_a) @ _unit(desc_b).T
    ab = S.argmax(1)
    ba = S.argmax(0)
    pairs = np.concatenate([np.stack([np.arange(len(desc_a)), ab], 1), np.stack([ba, np.arange(len(desc_b))], 1)])
    pairs, counts = np.unique(pairs, axis=0, return_counts=True)
    return pairs[:, 0], pairs[:, 1], S[pairs[:, 0], pairs[:, 1]].astype(np.float32), counts > 1


def lift_matches(mesh_a, mesh_b, views_a: dict, views_b: dict, feats_a: dict, feats_b: dict, shift: int,
                 foreground_rule: str, saliency_threshold: float, progress: bool = True,
                 extra_a: np.ndarray | None = None, extra_b: np.ndarray | None = None) -> dict:
    """Fuzzy 3D matches over all view pairs (A view v with B view of yaw ``+shift``, same roll/elevation).

    ``mesh_*``: ``(V, F)``; ``views_*``: render-views arrays + attrs; ``feats_*``: vit-features
    arrays. A match needs both patch centres to see their mesh. Returns the lift-matches arrays.
    ``extra_a/extra_b (v,gh,gw,c)``: descriptor columns appended to every patch's after the foreground is
    decided (the body landmarks' proximity block, :func:`nssm.views.pose.landmark_block`); with the pca rule
    (DINOv2 keys, whose length is arbitrary) the keys are scaled to unit length first.
    """
    from tqdm import tqdm

    from nssm.views.features import patch_centres
    from nssm.views.render import lift_pixels

    n_yaw = int(views_a["n_yaw"])
    resolution = int(views_a["resolution"])
    ps = int(feats_a["patch_size"])
    centres = patch_centres(resolution, ps)
    key_b = {(int(y), int(r), float(e)): v for v, (y, r, e) in
             enumerate(zip(views_b["yaw_index"], views_b["roll_index"], views_b["elevation_deg"]))}
    out = {k: [] for k in ("src_face", "src_bary", "tgt_face", "tgt_bary", "view", "similarity", "mutual")}
    n_empty = 0
    for va in tqdm(range(len(views_a["yaw_index"])), desc="lift matches", unit="view", disable=not progress):
        key = ((int(views_a["yaw_index"][va]) + shift) % n_yaw, int(views_a["roll_index"][va]),
               float(views_a["elevation_deg"][va]))
        vb = key_b.get(key)
        if vb is None:
            raise MatchingError(f"view {va} of A has no counterpart in B's renders (yaw, roll, elevation) = {key}")
        da = feats_a["match"][va].reshape(-1, feats_a["match"].shape[-1]).astype(np.float32)
        db = feats_b["match"][vb].reshape(-1, feats_b["match"].shape[-1]).astype(np.float32)
        if foreground_rule == "pca":
            from nssm.views.dinov2 import pca_foreground

            fa, fb = pca_foreground(da, db, feats_a["saliency"][va].ravel(), feats_b["saliency"][vb].ravel(),
                                    threshold=saliency_threshold)
        else:
            fa, fb = feats_a["foreground"][va].ravel(), feats_b["foreground"][vb].ravel()
        if extra_a is not None:
            if foreground_rule == "pca":
                da, db = _unit(da), _unit(db)
            da = np.hstack([da, extra_a[va].reshape(len(da), -1)])
            db = np.hstack([db, extra_b[vb].reshape(len(db), -1)])
        ia_all, ib_all = np.flatnonzero(fa), np.flatnonzero(fb)
        if len(ia_all) == 0 or len(ib_all) == 0:
            n_empty += 1
            continue
        ia, ib, sim, mutual = match_view(da[ia_all], db[ib_all])
        pa, pb = centres[ia_all[ia]], centres[ib_all[ib]]
        face_a, bary_a = lift_pixels(*mesh_a, views_a["rotation"][va], views_a["face_id"][va], pa, resolution,
                                     views_a["yfov_deg"], views_a["camera_distance"])
        face_b, bary_b = lift_pixels(*mesh_b, views_b["rotation"][vb], views_b["face_id"][vb], pb, resolution,
                                     views_b["yfov_deg"], views_b["camera_distance"])
        both = (face_a >= 0) & (face_b >= 0)
        out["src_face"].append(face_a[both])
        out["src_bary"].append(bary_a[both])
        out["tgt_face"].append(face_b[both])
        out["tgt_bary"].append(bary_b[both])
        out["view"].append(np.full(int(both.sum()), va, dtype=np.int64))
        out["similarity"].append(sim[both])
        out["mutual"].append(mutual[both])
    result = {k: (np.concatenate(v) if v else np.zeros((0, 3) if "bary" in k else 0)) for k, v in out.items()}
    result["src_face"] = result["src_face"].astype(np.int64)
    result["tgt_face"] = result["tgt_face"].astype(np.int64)
    result["view"] = result["view"].astype(np.int64)
    result["similarity"] = result["similarity"].astype(np.float32)
    result["mutual"] = result["mutual"].astype(bool)
    result["n_views_without_foreground"] = n_empty
    return result


def read_views(path):
    from nssm.artifact import read_artifact

    art = read_artifact(path, "render-views", fields=["face_id", "rotation", "yaw_index", "roll_index", "elevation_deg"])
    views = dict(art.arrays)
    for key in ("resolution", "yfov_deg", "camera_distance", "n_yaw", "n_roll"):
        views[key] = art.attrs[key]
    return views


def read_features(path):
    from nssm.artifact import read_artifact

    art = read_artifact(path, "vit-features")
    feats = dict(art.arrays)
    feats.update({k: art.attrs[k] for k in ("backend", "foreground_rule", "patch_size", "n_yaw")})
    return feats


def resolve_align_method(params: dict, backend: str) -> str:
    """``auto`` -> ``surface`` for the embedded backend, ``views`` (the paper's view strings) for dinov2."""
    method = params.get("method", "auto")
    if method == "auto":
        return "surface" if backend == "embedded" else "views"
    return method


