"""cone-selection (per pair): three corresponding, well separated cones: body landmarks found on both shapes
where there are three (``landmark_cones``; fewer are filled from the matches with ``landmark_fill``), else from
the fuzzy matches, by bipartite matching on the face x face count matrix.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from nssm.layout import Field, Layout
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="cone-selection", section="cone_selection", inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "matches": "lift-matches artifact of the pair"}, outputs={"out": "cone-selection artifact (.h5)"},
    optional_inputs={"features_a": "vit-features artifact of A (landmark_cones: its body landmarks)",
                     "features_b": "vit-features artifact of B"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="cone-selection",
        doc=(
            "One per pair. Three corresponding cones: pairs of faces agreed on by maximum bipartite matching of the "
            "face x face count matrix in both directions, ranked by count, accepted greedily when their mean "
            "geodesic separation (heat method, / sqrt(area)) to every accepted cone is at least tau. Cone k is "
            "vertex `vertices_a[k]` on A and `vertices_b[k]` on B (the vertex of the matched face nearest its centroid)."
        ),
        fields=(
            Field("vertices_a", "int64", (3,), "cone vertices on A"),
            Field("vertices_b", "int64", (3,), "cone vertices on B"),
            Field("faces_a", "int64", (3,), "the matched faces of A they come from"),
            Field("faces_b", "int64", (3,), "the matched faces of B"),
            Field("counts", "int64", (3,), "number of fuzzy matches between the two faces"),
            Field("separation", "float64", (3, 3), "mean of the two shapes' normalised geodesic distances"),
            Field("separation_a", "float64", (3, 3), "on A"),
            Field("separation_b", "float64", (3, 3), "on B"),
        ),
        attrs=(
            ("centre", "index of the cone that becomes the centre of the cut"),
            ("tau", "separation threshold finally used"),
            ("tau_requested", "configured threshold"),
            ("tau_lowered", "whether tau had to be lowered"),
            ("n_candidates", "agreed candidate pairs"),
            ("selection", "landmarks (body landmarks of both vit-features artifacts, cone_selection.landmark_cones), "
                          "landmarks+count (the one or two landmarks there were, the rest from the matches: "
                          "cone_selection.landmark_fill), count (ranked by match count), eccentric (by eccentricity "
                          "on A, where the count-ranked cones "
                          "failed cone_selection.layout_check: the reason follows), or off (no check, no landmarks)"),
            ("cone_landmarks_json", "the landmarks among the cones (JSON list of names; empty unless selection is "
                                    "landmarks or landmarks+count)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context):

    intake_a, intake_b, matches_path = inputs["intake_a"], inputs["intake_b"], inputs["matches"]
    from nssm.artifact import read_artifact, write_artifact
    from nssm.views.pose import landmark_names_json

    a = read_artifact(intake_a, "intake", fields=["vertices", "faces"])
    b = read_artifact(intake_b, "intake", fields=["vertices", "faces"])
    m = read_artifact(matches_path, "lift-matches", fields=["src_face", "tgt_face"])
    landmark_pairs, columns = None, []
    if params["landmark_cones"] and inputs.get("features_a") and inputs.get("features_b"):
        landmark_pairs, columns = shared_landmarks(inputs["features_a"], inputs["features_b"], a, b)

    cones = pair_cones(a, b, m["src_face"], m["tgt_face"], landmark_pairs, params)
    arrays = {
        "vertices_a": np.asarray(cones.vertices_a, dtype=np.int64),
        "vertices_b": np.asarray(cones.vertices_b, dtype=np.int64),
        "faces_a": np.asarray(cones.faces_a, dtype=np.int64),
        "faces_b": np.asarray(cones.faces_b, dtype=np.int64),
        "counts": np.asarray(cones.counts, dtype=np.int64),
        "separation": np.asarray(cones.separation, dtype=np.float64),
        "separation_a": np.asarray(cones.separation_a, dtype=np.float64),
        "separation_b": np.asarray(cones.separation_b, dtype=np.float64),
    }
    selection = cones.selection if params["layout_check"] or cones.landmarks else "off"
    features = {k: inputs[k] for k in ("features_a", "features_b") if inputs.get(k)}
    write_artifact(out, "cone-selection", arrays, params=params,
                   inputs={"intake_a": intake_a, "intake_b": intake_b, "matches": matches_path, **features},
                   attrs={"centre": int(cones.centre), "tau": float(cones.tau), "tau_requested": float(cones.tau_requested),
                          "tau_lowered": bool(cones.tau_lowered), "n_candidates": int(cones.n_candidates),
                          "selection": selection,
                          "cone_landmarks_json": landmark_names_json([columns[i] for i in cones.landmarks])},
                   code_fingerprint=ctx.fingerprint, clock=ctx.clock)
    if cones.tau_lowered:
        log.warning("tau lowered from %.3g to %.3g to find 3 separated cones", cones.tau_requested, cones.tau)
    log.info("cones A %s, B %s, centre %d, min separation %.3f, %s", arrays["vertices_a"].tolist(),
             arrays["vertices_b"].tolist(), cones.centre, cones.min_separation(),
             f"{selection}: landmarks {landmark_names_json([columns[i] for i in cones.landmarks])}"
             if cones.landmarks
             else f"from the fuzzy matches ({selection})")
    return cones


def pair_cones(a: dict, b: dict, src_face, tgt_face, landmark_pairs, params: dict):
    """The stage's choice of cones for meshes ``a``, ``b`` (intake's vertices and faces): :func:`select_cones` with
    the cone_selection section ``params`` and, where it asks for it, the layout check on both shapes. Shared with
    the benchmarks that ask what the stage would choose under other settings."""
    from nssm.param.cones import select_cones
    from nssm.param.square import layout_check

    def both_laid_out(cones_a, cones_b, centre):
        reasons = [f"{side}: {why}" for side, mesh, cones in (("A", a, cones_a), ("B", b, cones_b))
                   if (why := layout_check(mesh["vertices"], mesh["faces"], cones, centre))]
        return "; ".join(reasons) or None

    return select_cones(a["vertices"], a["faces"], b["vertices"], b["faces"], src_face, tgt_face,
                        n_cones=params["n_cones"], tau=params["tau"], tau_step=params["tau_step"],
                        tau_min=params["tau_min"], layout_check=both_laid_out if params["layout_check"] else None,
                        landmark_pairs=landmark_pairs, landmark_tau_min=params["landmark_tau_min"],
                        landmark_fill=params["landmark_fill"], landmark_tau=params["landmark_tau"])


def shared_landmarks(features_a, features_b, a: dict, b: dict):
    """:func:`nssm.views.pose.cone_landmark_pairs` of the two vit-features artifacts and intake meshes."""
    from nssm.artifact import read_artifact
    from nssm.views.pose import cone_landmark_pairs

    fields = ["landmark_face", "landmark_bary", "landmark_confidence", "landmark_usable"]
    fa, fb = (read_artifact(p, "vit-features", fields=fields) for p in (features_a, features_b))
    return cone_landmark_pairs(fa, fb, a, b)
