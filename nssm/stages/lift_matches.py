"""lift-matches (per pair): for every view pair (A's view and B's view shifted by the alignment),
cosine-similarity argmax matches between foreground patches in both directions (their union), lifted
from the patch centres to (face, barycentric) on both shapes through the face-id buffers.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from nssm.layout import Field, Layout
from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="lift-matches", section="lift_matches", inputs={"views_a": "render-views artifact of A", "views_b": "render-views artifact of B", "features_a": "vit-features artifact of A", "features_b": "vit-features artifact of B", "intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "align": "align artifact of the pair"}, outputs={"out": "lift-matches artifact (.h5)"},
    options=(Option("--saliency-threshold", type=float, default=0.05, help="dinov2 only: CLS saliency threshold that picks the PCA sign (vit_features.saliency_threshold)"),),
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="lift-matches",
        doc=(
            "One per pair. Fuzzy matches: for each view pair (A view, B view shifted by the alignment), the union of "
            "cosine-similarity argmax A->B and B->A between foreground patches, lifted from the patch centres to "
            "surface points through the face-id buffers (both must hit). Points are (face, barycentric) on the "
            "intake meshes."
        ),
        fields=(
            Field("src_face", "int64", ("k",), "face of A"),
            Field("src_bary", "float64", ("k", 3), "barycentric coordinates on A"),
            Field("tgt_face", "int64", ("k",), "face of B"),
            Field("tgt_bary", "float64", ("k", 3), "barycentric coordinates on B"),
            Field("view", "int64", ("k",), "view of A the match comes from"),
            Field("similarity", "float32", ("k",), "cosine similarity of the two patches"),
            Field("mutual", "bool", ("k",), "the pair is a mutual nearest neighbour (found in both directions)"),
        ),
        attrs=(
            ("shift", "alignment shift used"),
            ("n_views", "views matched"),
            ("n_views_without_foreground", "views skipped because one side had no foreground"),
            ("matches_per_view", "mean matches per view"),
            ("backend", "feature backend of both shapes"),
            ("landmark_columns_json", "the body landmarks usable on both shapes whose proximity was appended to the "
                                      "descriptors (names; empty with landmarks off or landmark_weight 0)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> dict:
    from nssm.matching.matches import MatchingError, lift_matches, read_features, read_views
    from nssm.views.pose import landmark_block, landmark_names_json, shared_columns
    views_a, views_b, features_a, features_b = (inputs[k] for k in ("views_a", "views_b", "features_a", "features_b"))
    intake_a, intake_b, align_path = inputs["intake_a"], inputs["intake_b"], inputs["align"]
    saliency_threshold = ctx.options["saliency_threshold"]
    from nssm.artifact import read_artifact, write_artifact

    align = read_artifact(align_path, "align")
    fa, fb = read_features(features_a), read_features(features_b)
    va, vb = read_views(views_a), read_views(views_b)
    ma = read_artifact(intake_a, "intake", fields=["vertices", "faces"])
    mb = read_artifact(intake_b, "intake", fields=["vertices", "faces"])
    rule = fa["foreground_rule"] if params["foreground_only"] else "all"
    if rule == "all":
        fa["foreground"] = np.ones_like(fa["foreground"])
        fb["foreground"] = np.ones_like(fb["foreground"])
        rule = "coverage"
    columns = shared_columns(fa, fb) if params["landmark_weight"] > 0 else np.zeros(0, np.int64)
    extra_a = extra_b = None
    if len(columns):
        extra_a = landmark_block(fa["patch_landmark"], columns, params["landmark_weight"])
        extra_b = landmark_block(fb["patch_landmark"], columns, params["landmark_weight"])
    result = lift_matches((ma["vertices"], ma["faces"]), (mb["vertices"], mb["faces"]), va, vb, fa, fb,
                          int(align.attrs["shift"]), rule, saliency_threshold, extra_a=extra_a, extra_b=extra_b)
    n = len(result["src_face"])
    if n == 0:
        raise MatchingError(f"{align_path}: zero matches survived lifting over {len(va['yaw_index'])} views "
                            f"({result['n_views_without_foreground']} views without foreground); check the renders")
    n_empty = result.pop("n_views_without_foreground")
    write_artifact(
        out, "lift-matches", result, params=params,
        inputs={"views_a": views_a, "views_b": views_b, "features_a": features_a, "features_b": features_b,
                "intake_a": intake_a, "intake_b": intake_b, "align": align_path},
        attrs={"shift": int(align.attrs["shift"]), "n_views": len(va["yaw_index"]),
               "n_views_without_foreground": int(n_empty), "matches_per_view": n / len(va["yaw_index"]),
               "backend": fa["backend"], "landmark_columns_json": landmark_names_json(columns)},
        code_fingerprint=ctx.fingerprint, clock=ctx.clock,
    )
    log.info("%d fuzzy matches (%.0f per view, %.0f%% mutual); %d body landmarks shared", n, n / len(va["yaw_index"]),
             100 * result["mutual"].mean(), len(columns))
    return result
