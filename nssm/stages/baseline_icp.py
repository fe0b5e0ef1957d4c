"""baseline-icp (per pair): nearest neighbour after our alignment, as the paper compares. A is rotated
about +Y by the yaw the align stage chose, rigidly registered to B by ICP (trimesh; rotation +
translation, optionally a uniform scale), then every vertex of A goes to its closest point on B and
every vertex of B to its closest point on registered A, as dense maps the evaluate stage scores.
"""

from __future__ import annotations

import logging
from pathlib import Path


from nssm.layout import DENSE_MAP_FIELDS, Field, Layout
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="baseline-icp", section="baseline_icp", inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "align": "align artifact of the pair (its yaw rotates A)"}, outputs={"out": "baseline-icp artifact (.h5)"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="baseline-icp",
        doc=(
            "One per pair. Nearest neighbour after our alignment: A rotated about +Y by the align artifact's "
            "`yaw_deg_of_b` (B is A rotated by it), registered to B's vertices by rigid ICP (trimesh; rotation + "
            "translation, + a uniform scale with `scale`), then every vertex of A to its closest point on B and "
            "every vertex of B to its closest point on registered A."
        ),
        fields=DENSE_MAP_FIELDS + (
            Field("transform", "float64", (4, 4), "[registered A, 1] = transform @ [A, 1] (the alignment yaw included)"),
        ),
        attrs=(
            ("yaw_deg", "the alignment yaw applied first (0 with use_alignment false)"),
            ("shift", "the align artifact's shift"),
            ("scale", "uniform scale of the transform (1 without scale)"),
            ("cost", "ICP's final mean squared distance to the matched points"),
            ("distance_aligned", "mean distance of A's vertices to B's nearest vertex after the alignment alone"),
            ("distance_registered", "the same after ICP"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> dict:
    from nssm.baselines.icp import icp_maps
    intake_a, intake_b, align_path = inputs["intake_a"], inputs["intake_b"], inputs["align"]
    from nssm.artifact import read_artifact, write_artifact

    a = read_artifact(intake_a, "intake", fields=["vertices", "faces"])
    b = read_artifact(intake_b, "intake", fields=["vertices", "faces"])
    align = read_artifact(align_path, "align", fields=["scores"])
    # the surface method's refined yaw is finer than the grid step the views need
    yaw = float(align.attrs.get("yaw_refined_deg", align.attrs["yaw_deg_of_b"])) if params["use_alignment"] else 0.0
    result = icp_maps(a["vertices"], a["faces"], b["vertices"], b["faces"], yaw_deg=yaw, scale=params["scale"],
                      max_iterations=params["max_iterations"], threshold=params["threshold"])
    arrays = {k: result[k] for k in ("map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary", "transform")}
    attrs = {"yaw_deg": yaw, "shift": int(align.attrs["shift"]), "scale": result["scale"], "cost": result["cost"],
             "distance_aligned": result["distance_aligned"], "distance_registered": result["distance_registered"]}
    write_artifact(
        out, "baseline-icp", arrays, params=params,
        inputs={"intake_a": intake_a, "intake_b": intake_b, "align": align_path}, attrs=attrs,
        code_fingerprint=ctx.fingerprint, clock=ctx.clock,
    )
    return attrs
