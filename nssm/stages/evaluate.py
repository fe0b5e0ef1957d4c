"""evaluate (per pair and method): Acc (mean geodesic error over the ground-truth rows / sqrt(area),
direct and symmetry-tolerant), Bij (A->B->A round trip) and Inv (flipped mapped triangles) of a
dense map -- ours (distill-map) or a baseline's -- plus cumulative error curves.
"""

from __future__ import annotations

import logging
from pathlib import Path


from nssm.layout import Field, Layout
from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="evaluate", section="evaluate", inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "map": "artifact holding the dense maps (distill-map or baseline-*)"}, outputs={"out": "evaluate artifact (.h5)"},
    options=(
        Option("--map-stage", default="distill-map", help="stage that wrote --map (distill-map, baseline-zoomout, baseline-icp, baseline-bim)"),
        Option("--adapter", required=True, help="dataset adapter (ground-truth format): toy, faust_r, shrec07, ..."),
        Option("--dataset-root", type=Path, required=True, help="dataset folder"),
        Option("--method", default=None, help="method name recorded in the artifact (default: nssm for distill-map, else the stage's suffix)"),
        Option("--src", required=True, help="source shape name"),
        Option("--tgt", required=True, help="target shape name"),
    ),
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="evaluate",
        doc=(
            "One per pair and method. Errors are geodesic distances on the target divided by sqrt(area of the "
            "target) (the datasets' convention; heat-method geodesics). Rows are the dataset's ground-truth "
            "rows whose vertices survived intake. Bij is per source vertex, normalised by sqrt(area of the source)."
        ),
        fields=(
            Field("gt_source_vertex", "int64", ("k",), "ground-truth row: vertex of A (intake numbering)"),
            Field("gt_target_vertex", "int64", ("k",), "ground-truth row: vertex of B (intake numbering)"),
            Field("errors", "float64", ("k",), "direct error of each row"),
            Field("errors_sym", "float64", ("k",), "symmetry-tolerant error: min of direct and symmetric", True),
            Field("curve_thresholds", "float64", ("t",), "error thresholds of the cumulative curves"),
            Field("curve", "float64", ("t",), "fraction of rows with direct error <= threshold"),
            Field("curve_sym", "float64", ("t",), "the same for the symmetry-tolerant error", True),
            Field("bij_errors", "float64", ("n_bij",), "distance of each evaluated vertex of A (all of them, or "
                  "bij_vertices) to its image after A->B->A"),
            Field("bij_vertices", "int64", ("n_bij",), "the vertices of A Bij was evaluated on, where A has more than "
                  "evaluate.bij_max_vertices (a seeded uniform random subset); absent when all were", True),
            Field("flipped", "bool", ("m_a",), "mapped faces of A whose orientation disagrees with B's surface"),
        ),
        attrs=(
            ("method", "which map was evaluated (nssm, nssm_distill, nssm_zoomout or a baseline: nssm.catalog.METHODS)"),
            ("src", "source shape"),
            ("tgt", "target shape"),
            ("acc", "mean direct error"),
            ("acc_sym", "mean symmetry-tolerant error (NaN without a symmetric ground truth)"),
            ("bij", "mean of bij_errors"),
            ("inv", "fraction of flipped faces"),
            ("acc_shrec19_track", "shrec19 only: mean error in the track's own normalisation (vertex map, "
             "Dijkstra distance / per-pair diameter estimate; metrics.shrec19_track_errors)"),
            ("n_gt_rows", "ground-truth rows evaluated"),
            ("n_gt_rows_dropped", "rows dropped because intake removed one of their vertices"),
            ("n_bij_vertices", "vertices of A Bij was evaluated on (absent in artifacts written before 2026-12-24: all)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> dict:
    from nssm.errors import DatasetError
    from nssm.evaluation.evaluate import evaluate_maps, load_ground_truth
    intake_a, intake_b, map_path = inputs["intake_a"], inputs["intake_b"], inputs["map"]
    o = ctx.options
    map_stage, adapter_name, root, src, tgt, method = (o[k] for k in ("map_stage", "adapter", "dataset_root", "src", "tgt", "method"))
    from nssm.artifact import read_artifact, write_artifact
    from nssm.catalog import METHOD_BY_NAME
    from nssm.evaluation.metrics import vertex_map_to_dense

    a = read_artifact(intake_a, "intake")
    b = read_artifact(intake_b, "intake")
    m = read_artifact(map_path, map_stage)
    vertex_fields = getattr(METHOD_BY_NAME.get(method), "vertex_fields", None)
    if vertex_fields is not None:  # a vertex map (nssm_zoomout): each vertex onto a vertex, as one-hot barycentrics
        map_ab = vertex_map_to_dense(m[vertex_fields[0]], len(b["vertices"]), b["faces"])
        map_ba = vertex_map_to_dense(m[vertex_fields[1]], len(a["vertices"]), a["faces"])
    else:
        map_ab = (m["map_ab_face"], m["map_ab_bary"])
        map_ba = (m["map_ba_face"], m["map_ba_bary"])
    if len(map_ab[0]) != len(a["vertices"]) or len(map_ba[0]) != len(b["vertices"]):
        raise DatasetError(
            f"{map_path}: the map has {len(map_ab[0])} -> {len(map_ba[0])} rows but the pair's meshes have "
            f"{len(a['vertices'])} and {len(b['vertices'])} vertices; it belongs to another pair -- rerun it"
        )
    if map_ab[0].max() >= len(b["faces"]) or map_ba[0].max() >= len(a["faces"]):
        raise DatasetError(f"{map_path}: face ids out of range for this pair's meshes -- it belongs to another pair")
    truth = load_ground_truth(adapter_name, root, src, tgt, a, b)
    result = evaluate_maps(a["vertices"], a["faces"], b["vertices"], b["faces"], map_ab, map_ba, truth, params)
    if method is None:
        method = "nssm" if map_stage == "distill-map" else map_stage.removeprefix("baseline-")
    attrs = {**result["attrs"], "method": method, "src": src, "tgt": tgt}
    write_artifact(
        out, "evaluate", result["arrays"], params=params,
        inputs={"intake_a": intake_a, "intake_b": intake_b, "map": map_path}, attrs=attrs,
        code_fingerprint=ctx.fingerprint, clock=ctx.clock,
    )
    log.info("%s -> %s (%s): Acc %.4f, Acc_sym %.4f, Bij %.4f, Inv %.4f", src, tgt, method, attrs["acc"],
             attrs["acc_sym"], attrs["bij"], attrs["inv"])
    return attrs
