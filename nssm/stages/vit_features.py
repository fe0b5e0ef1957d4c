"""vit-features (per shape): per-patch descriptors and foreground of every view, from the DINOv2
ONNX model (backend dinov2) or from the embedded backend that needs no downloaded weights
(intrinsic WKS + view-frame cues); backend auto picks dinov2 when --onnx-path exists.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from nssm.layout import Field, Layout
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="vit-features", section="vit_features", inputs={"views": "render-views artifact of the shape", "intake": "intake artifact of the shape"}, outputs={"out": "vit-features artifact (.h5)"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="vit-features",
        doc=(
            "One per shape. Per-patch descriptors of every view of render-views, on a `gh x gw` grid of "
            "`patch_size`-pixel patches (row-major, patch (r, c) centred at pixel (c + 0.5, r + 0.5) * patch_size). "
            "Backend `embedded`: WKS + camera-frame normal + silhouette-relative position, foreground = the patch "
            "centre sees the mesh. Backend `dinov2`: attention keys, foreground decided per pair from the keys and "
            "`saliency` (joint PCA)."
        ),
        fields=(
            Field("match", "float16", ("v", "gh", "gw", "d"), "matching descriptors of every view"),
            Field("align", "float16", ("a", "gh", "gw", "d_align"), "alignment descriptors of the roll-0 view of each yaw"),
            Field("align_view", "int64", ("a",), "the view index of each row of `align` (one per yaw, in yaw order)"),
            Field("foreground", "bool", ("v", "gh", "gw"), "foreground patches (per shape)"),
            Field("saliency", "float32", ("v", "gh", "gw"), "CLS-attention saliency in [0,1] (embedded: coverage)"),
            Field("vertex_descriptor", "float32", ("n", "e"),
                  "per-vertex WKS, unit rows (both backends; what align's surface method compares)"),
            Field("landmark_face", "int64", ("K",),
                  "face of each body landmark of `nssm.views.pose.USED` (-1: not found, or landmarks off)"),
            Field("landmark_bary", "float64", ("K", 3), "its barycentric coordinates (NaN where not found)"),
            Field("landmark_confidence", "float64", ("K",),
                  "weighted share of the landmark's lifts within landmark_agree_radius of it (0: not found)"),
            Field("landmark_lifts", "int64", ("K",), "views in which the model saw the landmark"),
            Field("landmark_usable", "bool", ("K",),
                  "confidence >= landmark_min_confidence: the landmarks a pair may compare (where both shapes have them)"),
            Field("vertex_landmark", "float32", ("n", "K"),
                  "Gaussian of each vertex's geodesic distance to each usable landmark (0 for the others)"),
            Field("patch_landmark", "float16", ("v", "gh", "gw", "K"),
                  "vertex_landmark at each patch (mean over the patch's pixels that see the mesh)"),
        ),
        attrs=(
            ("backend", "embedded or dinov2 (what `auto` chose)"),
            ("foreground_rule", "coverage (per shape) or pca (per pair, the paper's rule)"),
            ("patch_size", "patch side in pixels"),
            ("grid_h", "patch grid rows"),
            ("grid_w", "patch grid columns"),
            ("n_yaw", "yaws of the render grid"),
            ("n_roll", "rolls of the render grid"),
            ("landmarks", "pose (MediaPipe's pose landmark model ran) or off (what `auto` chose)"),
            ("landmark_model_sha256", "sha256 of the pose landmark model file (empty when off)"),
            ("landmark_views", "near-upright views the pose model ran on"),
            ("landmark_views_posed", "of those, views whose pose score reached landmark_min_score"),
            ("landmark_median_score", "median pose score over those views (below landmark_min_median_score: no landmark usable)"),
            ("landmark_views_turned", "views whose crop the model read turned (landmark_turns; 0: all upright)"),
            ("landmark_crop_margin", "crop size / silhouette's bounding square of the landmarks kept (1.25, or landmark_wide_margin; 0: off)"),
            ("landmark_crossed_json", "landmarks found on the other side's limb and not used (landmark_side_check)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> dict:
    from nssm.artifact import read_artifact, write_artifact
    from nssm.views.features import (
        FeatureError,
        align_views,
        dinov2_features,
        embedded_align_columns,
        embedded_features,
        resolve_backend,
        wave_kernel_signature,
    )
    from nssm.views.pose import landmark_fields, landmark_names_json

    views_path, intake_path = inputs["views"], inputs["intake"]
    threads, root = ctx.threads, ctx.repo

    views_art = read_artifact(views_path, "render-views")
    mesh = read_artifact(intake_path, "intake", fields=["vertices", "faces"])
    views = dict(views_art.arrays)
    for key in ("resolution", "yfov_deg", "camera_distance", "n_yaw", "n_roll"):  # rgb too: the pose model reads it
        views[key] = views_art.attrs[key]
    backend = resolve_backend(params, root)
    a_views = align_views(views["yaw_index"], views["roll_index"], int(views["n_yaw"]), int(views["n_roll"]))
    if backend == "embedded":
        try:
            feats = embedded_features(mesh["vertices"], mesh["faces"], views, params)
        except FeatureError as exc:
            raise FeatureError(f"{views_path}: {exc}") from exc
        align = feats["match"][a_views][..., embedded_align_columns(params)]
        rule = "coverage"
    else:
        onnx = Path(params["onnx_path"])
        if root is not None and not onnx.is_absolute():
            onnx = Path(root) / onnx
        feats = dinov2_features(views, params, onnx, threads, device=ctx.device)
        align = feats["align_all"][a_views]
        rule = "pca"
        # the surface alignment method compares per-vertex WKS whatever the view backend
        feats["vertex_descriptor"] = wave_kernel_signature(mesh["vertices"], mesh["faces"], params["embedded_n_eigenpairs"],
                                                         params["embedded_n_descriptors"]).astype(np.float32)
    lm = landmark_fields(mesh["vertices"], mesh["faces"], views, params, threads, root)
    empty = np.flatnonzero(~feats["foreground"].any(axis=(1, 2)))
    if len(empty):
        log.warning("%s: %d of %d views have no foreground patch (first: view %d)", views_path, len(empty),
                    len(feats["foreground"]),
                    empty[0])
    gh, gw = feats["foreground"].shape[1:]
    write_artifact(
        out,
        "vit-features",
        {
            "match": feats["match"].astype(np.float16),
            "align": align.astype(np.float16),
            "align_view": a_views,
            "foreground": feats["foreground"],
            "saliency": feats["saliency"].astype(np.float32),
            "vertex_descriptor": feats["vertex_descriptor"],
            "landmark_face": lm["face"],
            "landmark_bary": lm["bary"],
            "landmark_confidence": lm["confidence"],
            "landmark_lifts": lm["n_lifts"],
            "landmark_usable": lm["usable"],
            "vertex_landmark": lm["vertex"],
            "patch_landmark": lm["patch"].astype(np.float16),
        },
        params=params,
        inputs={"views": views_path, "intake": intake_path},
        attrs={"backend": backend, "foreground_rule": rule, "patch_size": int(params["patch_size"]),
               "grid_h": int(gh), "grid_w": int(gw), "n_yaw": int(views["n_yaw"]), "n_roll": int(views["n_roll"]),
               "landmarks": lm["rule"], "landmark_model_sha256": lm["sha256"], "landmark_views": lm["n_views"],
               "landmark_views_posed": lm["n_views_posed"], "landmark_median_score": lm["median_score"],
               "landmark_views_turned": lm["n_turned"], "landmark_crop_margin": lm["margin"],
               "landmark_crossed_json": landmark_names_json(np.flatnonzero(lm["crossed"]))},
        code_fingerprint=ctx.fingerprint,
        clock=ctx.clock,
    )
    log.info("%s: backend %s, %d views, %dx%d patches, descriptor %d; landmarks %s (%d of %d landmarks with "
             "enough confidence)", views_path, backend, len(feats["foreground"]), gh, gw, feats["match"].shape[-1],
             lm["rule"], int(lm["usable"].sum()), len(lm["usable"]))
    return {"backend": backend}
