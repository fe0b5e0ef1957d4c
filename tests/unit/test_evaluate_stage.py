"""The evaluate stage reads each method's map where the catalog says: dense maps, or (nssm_zoomout) the
vertex maps refine-map stores beside its final map."""

from pathlib import Path

import numpy as np

from nssm.artifact import write_artifact
from nssm.cli import Context
from nssm.config import section_defaults
from nssm.evaluation.evaluate import load_ground_truth
from nssm.stages import evaluate as evaluate_stage
from nssm.stages import intake as intake_stage

REPO = Path(__file__).resolve().parents[2]
TOY = REPO / "data" / "toy"


def test_nssm_zoomout_is_scored_on_refine_maps_vertex_map_and_nssm_on_its_dense_map(tmp_path):
    ia, ib = tmp_path / "intake_A.h5", tmp_path / "intake_B.h5"
    a = intake_stage.run({"mesh": TOY / "creature_A.off"}, ia, section_defaults("intake"), Context())
    b = intake_stage.run({"mesh": TOY / "creature_B.off"}, ib, section_defaults("intake"), Context())
    truth = load_ground_truth("toy", TOY, "creature_A", "creature_B",
                              {"vertex_from_input": a.vertex_from_input}, {"vertex_from_input": b.vertex_from_input})
    n_a, n_b = len(a.vertices), len(b.vertices)
    vertex_ab = np.zeros(n_a, dtype=np.int64)
    vertex_ab[truth.x] = truth.y  # the ground truth itself, as a vertex map
    write_artifact(tmp_path / "refine-map.h5", "refine-map", {
        # the dense map sends all of A to one corner of B's face 0: far from right
        "map_ab_face": np.zeros(n_a, dtype=np.int64), "map_ab_bary": np.tile([1.0, 0, 0], (n_a, 1)),
        "map_ba_face": np.zeros(n_b, dtype=np.int64), "map_ba_bary": np.tile([1.0, 0, 0], (n_b, 1)),
        "zoomout_vertex_ab": vertex_ab, "zoomout_vertex_ba": np.zeros(n_b, dtype=np.int64),
        "mapped_uv_a": np.zeros((1, 2)), "h_weights": np.zeros(1, dtype=np.float32),
        "cones_b": np.arange(3, dtype=np.int64)},
        params={}, attrs={"refined": True})

    def score(method):
        options = {"map_stage": "refine-map", "adapter": "toy", "dataset_root": str(TOY), "src": "creature_A",
                   "tgt": "creature_B", "method": method}
        return evaluate_stage.run({"intake_a": ia, "intake_b": ib, "map": tmp_path / "refine-map.h5"},
                                  tmp_path / f"evaluate-{method}.h5", section_defaults("evaluate"),
                                  Context(options=options))

    zoomout, final = score("nssm_zoomout"), score("nssm")
    assert zoomout["acc"] < 1e-3 and zoomout["method"] == "nssm_zoomout"
    assert final["acc"] > 0.1
