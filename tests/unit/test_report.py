"""The batch table: per-pair rows, means over the pairs that finished, failed pairs listed with their error."""

import numpy as np

from nssm.artifact import write_artifact
from nssm.report.collect import collect, markdown_table


def _evaluate(path, acc, bij, inv):
    k, t = 4, 3
    arrays = {
        "gt_source_vertex": np.arange(k), "gt_target_vertex": np.arange(k), "errors": np.full(k, acc),
        "curve_thresholds": np.linspace(0, 1, t), "curve": np.ones(t), "bij_errors": np.full(5, bij),
        "flipped": np.zeros(6, dtype=bool),
    }
    attrs = {"acc": acc, "acc_sym": float("nan"), "bij": bij, "inv": inv, "n_gt_rows": k, "n_gt_rows_dropped": 0,
             "method": "x"}
    write_artifact(path, "evaluate", arrays, params={}, attrs=attrs)


def test_table_has_means_and_lists_failures(tmp_path):
    base = tmp_path / "d" / "pairs"
    for (src, tgt), acc in ((("a", "b"), 0.1), (("c", "d"), 0.3)):
        (base / src / tgt).mkdir(parents=True)
        _evaluate(base / src / tgt / "evaluate-nssm.h5", acc, 0.0, 0.0)
        _evaluate(base / src / tgt / "evaluate-zoomout.h5", acc / 2, 0.2, 0.1)
    (base / "e" / "f").mkdir(parents=True)
    rows = collect(tmp_path, "d", [("a", "b"), ("c", "d"), ("e", "f")], ["nssm", "zoomout"])
    table = markdown_table(rows, ["nssm", "zoomout"])
    mean_row = [line for line in table.splitlines() if line.startswith("| **mean**")][0]
    assert "nssm: 2/3 pairs" in mean_row and "| 0.200 |" in mean_row and "| 0.100 |" in mean_row
    assert "e -> f (nssm)" in table and "does not exist" in table
