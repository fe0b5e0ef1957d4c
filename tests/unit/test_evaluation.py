"""The evaluate stage's ground-truth translation and its refusal of maps from another pair."""

import numpy as np
import pytest

from nssm.artifact import write_artifact
from nssm.config import section_defaults
from nssm.errors import DatasetError
from nssm.cli import Context
from nssm.evaluation.evaluate import evaluate_maps, load_ground_truth
from nssm.stages import evaluate, intake
from nssm.data.meshio import read_mesh, write_off
from nssm.evaluation.metrics import identity_map

PARAMS = section_defaults("evaluate")


def test_identity_on_a_faust_shape_scores_zero(shared_data, tmp_path):
    root = shared_data / "faust_r"
    intake.run({"mesh": root / "vtx_5k" / "tr_reg_000.off"}, tmp_path / "a.h5", section_defaults("intake"), Context())
    from nssm.artifact import read_artifact

    a = read_artifact(tmp_path / "a.h5", "intake")
    truth = load_ground_truth("faust_r", root, "tr_reg_000", "tr_reg_000", a, a)
    assert truth.n_dropped == 0 and len(truth.x) == 5000 and np.array_equal(truth.x, truth.y)
    ident = identity_map(len(a["vertices"]), a["faces"])
    out = evaluate_maps(a["vertices"], a["faces"], a["vertices"], a["faces"], ident, ident, truth, PARAMS)
    assert out["attrs"]["acc"] == pytest.approx(0.0, abs=1e-9) and out["attrs"]["acc_sym"] == pytest.approx(0.0, abs=1e-9)
    assert out["attrs"]["bij"] == pytest.approx(0.0, abs=1e-6) and out["attrs"]["inv"] == 0.0
    assert out["arrays"]["curve"][0] == 1.0
    assert out["attrs"]["n_bij_vertices"] == len(a["vertices"]) and "bij_vertices" not in out["arrays"]
    # above bij_max_vertices, Bij is measured on a recorded subset of A's vertices
    part = evaluate_maps(a["vertices"], a["faces"], a["vertices"], a["faces"], ident, ident, truth,
                         {**PARAMS, "bij_max_vertices": 800})
    assert part["attrs"]["n_bij_vertices"] == 800 and part["arrays"]["bij_vertices"].shape == (800,)
    assert part["arrays"]["bij_errors"].shape == (800,) and part["attrs"]["bij"] == pytest.approx(0.0, abs=1e-6)


def test_rows_of_removed_vertices_are_dropped_and_counted(shared_data, tmp_path):
    root = shared_data / "faust_r"
    V, F = read_mesh(root / "vtx_5k" / "tr_reg_001.off")
    # an extra unreferenced vertex at the front shifts every id: intake must undo it
    bad_root = tmp_path / "faust_r"
    (bad_root / "vtx_5k" / "corres").mkdir(parents=True)
    write_off(bad_root / "vtx_5k" / "tr_reg_001.off", np.vstack([[9.0, 9.0, 9.0], V]), F + 1)
    ids = np.loadtxt(root / "vtx_5k" / "corres" / "tr_reg_001.vts", dtype=int)
    sym = np.loadtxt(root / "vtx_5k" / "corres" / "tr_reg_001.sym.vts", dtype=int)
    ids[0] = 1  # row 0 now points at the removed vertex (1-based id 1)
    np.savetxt(bad_root / "vtx_5k" / "corres" / "tr_reg_001.vts", ids + (np.arange(len(ids)) > 0), fmt="%d")
    np.savetxt(bad_root / "vtx_5k" / "corres" / "tr_reg_001.sym.vts", sym + 1, fmt="%d")
    intake.run({"mesh": bad_root / "vtx_5k" / "tr_reg_001.off"}, tmp_path / "b.h5", section_defaults("intake"), Context())
    from nssm.artifact import read_artifact

    b = read_artifact(tmp_path / "b.h5", "intake")
    truth = load_ground_truth("faust_r", bad_root, "tr_reg_001", "tr_reg_001", b, b)
    assert truth.n_dropped == 1 and len(truth.x) == 4999
    original = np.loadtxt(root / "vtx_5k" / "corres" / "tr_reg_001.vts", dtype=int) - 1
    assert np.array_equal(truth.x, original[1:])


def test_a_map_of_another_pair_is_refused(tmp_path):
    toy = __import__("conftest").REPO / "data" / "toy"
    intake.run({"mesh": toy / "creature_A.off"}, tmp_path / "a.h5", section_defaults("intake"), Context())
    intake.run({"mesh": toy / "creature_B.off"}, tmp_path / "b.h5", section_defaults("intake"), Context())
    face, bary = np.zeros(10, dtype=np.int64), np.full((10, 3), 1.0 / 3.0)
    arrays = {"map_ab_face": face, "map_ab_bary": bary, "map_ba_face": face, "map_ba_bary": bary}
    write_artifact(tmp_path / "m.h5", "baseline-zoomout", arrays, params={})
    with pytest.raises(DatasetError, match="m.h5: the map has 10 -> 10 rows.*2506 and 3018 vertices"):
        evaluate.run({"intake_a": tmp_path / "a.h5", "intake_b": tmp_path / "b.h5", "map": tmp_path / "m.h5"},
                     tmp_path / "e.h5", PARAMS,
                     Context(options={"map_stage": "baseline-zoomout", "adapter": "toy", "dataset_root": toy,
                                      "src": "creature_A", "tgt": "creature_B", "method": None}))
    assert not (tmp_path / "e.h5").exists()
