"""align (per pair): rotation of B about +Y, as a shift on the shared yaw grid. Method views: the
shift maximising the best-buddy counts between the roll-0 views of A and B (the paper's view
strings). Method surface: best buddies of per-vertex WKS + position + normal on the surfaces,
refined to a continuous yaw. auto: surface for the embedded backend, views for dinov2.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from nssm.layout import Field, Layout
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="align", section="align", inputs={"features_a": "vit-features artifact of the source shape", "features_b": "vit-features artifact of the target shape", "intake_a": "intake artifact of the source shape (method surface)", "intake_b": "intake artifact of the target shape (method surface)"}, outputs={"out": "align artifact (.h5)"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="align",
        doc=(
            "One per pair. Rotation of B about +Y on the shared yaw grid: view i of A shows the same side as view "
            "(i + shift) mod n_yaw of B. Method `views`: the score of shift s is the sum over yaws of best-buddy counts "
            "between the roll-0 views. Method `surface`: best buddies of per-vertex [WKS, position, normal] with A "
            "turned by the yaw of s, then refined to a continuous yaw whose nearest grid step is the shift."
        ),
        fields=(Field("scores", "float64", ("n_yaw",), "score of every shift"),),
        attrs=(
            ("shift", "the chosen shift (ties: smallest rotation)"),
            ("yaw_deg_of_b", "B is A rotated by this angle about +Y"),
            ("n_yaw", "yaws of the view grid the shift counts in"),
            ("margin", "best score / second best"),
            ("backend", "feature backend used"),
            ("method", "views, surface or none (align disabled)"),
            ("yaw_refined_deg", "surface method only: the refined continuous yaw of B relative to A"),
            ("landmark_columns_json", "surface method only: the body landmarks usable on both shapes whose proximity "
                                      "was appended to the WKS rows (names; empty when none or surface_landmark_weight 0)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> int:
    from nssm.artifact import read_artifact, write_artifact
    from nssm.matching.matches import (
        MatchingError,
        alignment_scores,
        choose_shift,
        read_features,
        resolve_align_method,
        surface_alignment,
        surface_samples,
    )
    from nssm.views.pose import landmark_block, landmark_names_json, shared_columns

    features_a, features_b = inputs["features_a"], inputs["features_b"]
    intake_a, intake_b = inputs.get("intake_a"), inputs.get("intake_b")

    fa, fb = read_features(features_a), read_features(features_b)
    n = int(fa["n_yaw"])
    if fa["backend"] != fb["backend"]:
        raise MatchingError(f"{features_a} and {features_b} come from different backends "
                            f"({fa['backend']} vs {fb['backend']}); recompute one of them")
    if int(fb["n_yaw"]) != n:
        raise MatchingError(f"{features_a} and {features_b} were rendered on different yaw grids "
                            f"({n} vs {int(fb['n_yaw'])} yaws); render both with the same render_views.n_yaw")
    method = resolve_align_method(params, fa["backend"]) if params["enabled"] else "none"
    refined = None
    inputs = {"features_a": features_a, "features_b": features_b}
    if intake_a is not None and intake_b is not None:
        inputs.update({"intake_a": intake_a, "intake_b": intake_b})
    if method == "views":
        fg_a = fa["foreground"][fa["align_view"]]
        fg_b = fb["foreground"][fb["align_view"]]
        scores = alignment_scores(fa["align"].astype(np.float32), fg_a, fb["align"].astype(np.float32), fg_b)
        shift = choose_shift(scores)
    elif method == "surface":
        if intake_a is None or intake_b is None:
            raise MatchingError("align method 'surface' needs the intake artifacts of both shapes (--intake-a/--intake-b)")
        samples = []
        weight = float(params["surface_landmark_weight"])
        columns = shared_columns(fa, fb) if weight > 0 else np.zeros(0, np.int64)
        for feats, feats_path, intake in ((fa, features_a, intake_a), (fb, features_b, intake_b)):
            mesh = read_artifact(intake, "intake", fields=["vertices", "faces"])
            if len(feats["vertex_descriptor"]) != len(mesh["vertices"]):
                raise MatchingError(f"{feats_path} has descriptors of {len(feats['vertex_descriptor'])} vertices but "
                                    f"{intake} has {len(mesh['vertices'])}; recompute vit-features from this intake")
            descriptor = feats["vertex_descriptor"]
            if len(columns):
                descriptor = np.hstack([descriptor, landmark_block(feats["vertex_landmark"], columns, weight)])
            samples.append(surface_samples(mesh["vertices"], mesh["faces"], descriptor, int(params["surface_samples"])))
        scores, shift, refined = surface_alignment(samples[0], samples[1], n, float(params["surface_position_weight"]),
                                                   float(params["surface_normal_weight"]),
                                                   int(params["surface_refine_candidates"]))
    elif method == "none":
        scores = np.zeros(n)
        shift = 0
    else:
        raise MatchingError(f"unknown align method '{method}' (auto, views or surface)")
    ordered = np.sort(scores)[::-1]
    margin = float(ordered[0] / ordered[1]) if n > 1 and ordered[1] > 0 else float("inf")
    yaw_b = (-shift % n) * 360.0 / n
    attrs = {"shift": int(shift), "n_yaw": n, "yaw_deg_of_b": float(yaw_b), "margin": margin,
             "backend": fa["backend"], "method": method}
    if refined is not None:
        attrs["yaw_refined_deg"] = float(refined)
    if method == "surface":
        attrs["landmark_columns_json"] = landmark_names_json(columns)
    write_artifact(out, "align", {"scores": scores.astype(np.float64)}, params=params, inputs=inputs,
                   attrs=attrs, code_fingerprint=ctx.fingerprint, clock=ctx.clock)
    log.info("%s: shift %d of %d (B is A rotated by %.1f deg about +Y%s), score margin %.3f", method, shift, n, yaw_b,
             f"; refined {refined:.1f} deg" if refined is not None else "", margin)
    return shift
