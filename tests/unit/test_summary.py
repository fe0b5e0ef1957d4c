"""The console summary: every evaluate-<method>.h5 of a pair, its map, the figures and the report."""

import subprocess
import sys

import numpy as np
import yaml

from nssm.artifact import write_artifact
from nssm.report.summary import MAX_PAIR_ROWS, summary_text

from conftest import REPO


def _evaluation(pair_dir, method, acc, map_name):
    map_path = pair_dir / map_name
    map_path.write_text("a map")
    t = np.linspace(0, 0.5, 11)
    write_artifact(pair_dir / f"evaluate-{method}.h5", "evaluate", {
        "gt_source_vertex": np.arange(3), "gt_target_vertex": np.arange(3), "errors": np.full(3, acc),
        "curve_thresholds": t, "curve": (t >= acc).astype(float), "bij_errors": np.zeros(4),
        "flipped": np.zeros(5, dtype=bool)}, params={}, inputs={"map": map_path},
        attrs={"acc": acc, "acc_sym": float("nan"), "bij": 0.002, "inv": 0.0004, "n_gt_rows": 3,
               "n_gt_rows_dropped": 0, "method": method})


def test_summary_lists_every_method_present_with_its_map_figures_and_report(tmp_path):
    pair = tmp_path / "results" / "toy" / "pairs" / "a" / "b"
    pair.mkdir(parents=True)
    _evaluation(pair, "zoomout", 0.018, "baseline-zoomout.h5")
    _evaluation(pair, "nssm", 0.030, "distill-map.h5")
    _evaluation(pair, "nssm_refined", 0.025, "refine-map.h5")  # a method the summary was not told about
    (pair / "evaluate-icp.h5").write_text("not an artifact")
    (pair / "figures").mkdir()
    for name in ("transfer.png", "transfer_A.ply", "transfer_B.ply"):
        (pair / "figures" / name).write_text("")
    page = tmp_path / "results" / "bench" / "demo.html"
    page.parent.mkdir(parents=True)
    page.write_text("<html></html>")
    text = summary_text(tmp_path / "results", {"toy": [("a", "b"), ("b", "a")]}, page)
    lines = text.splitlines()
    methods = [line.split()[0] for line in lines if line.startswith("    ") and line.split()[0] in
               ("nssm", "nssm_refined", "zoomout", "icp")]
    assert methods == ["nssm", "nssm_refined", "icp", "zoomout"]  # ours first
    nssm = next(line for line in lines if line.split()[:1] == ["nssm"])
    assert nssm.split()[1:4] == ["0.030", "0.002", "0.000"] and nssm.endswith(str(pair / "distill-map.h5"))
    assert any("icp" in line and "unreadable" in line and "not an HDF5 file" in line for line in lines)
    assert f"figures: {pair / 'figures'}/ transfer.png, transfer_A.ply, transfer_B.ply" in text
    assert "  b -> a" in text and "no evaluation: not run" in text  # the second pair has nothing yet
    assert f"report: {page}" in text


def test_a_large_batch_is_summarised_by_its_means(tmp_path):
    pairs = [(f"s{i}", f"t{i}") for i in range(MAX_PAIR_ROWS + 2)]
    for i, (src, tgt) in enumerate(pairs[:-1]):
        pair = tmp_path / "toy" / "pairs" / src / tgt
        pair.mkdir(parents=True)
        _evaluation(pair, "nssm", 0.01 * (1 + i % 2), "distill-map.h5")
    text = summary_text(tmp_path, {"toy": pairs})
    row = next(line.split() for line in text.splitlines() if line.strip().startswith("nssm"))
    assert row[1] == str(len(pairs) - 1) and abs(float(row[2]) - 0.01 * (1 + 5 / 11)) < 1e-3
    assert "1 pair(s) without an evaluation, first: " in text and "report:" not in text


def test_script_reads_the_pairs_of_the_config(tmp_path):
    pair = tmp_path / "results" / "toy" / "pairs" / "creature_A" / "creature_B"
    pair.mkdir(parents=True)
    _evaluation(pair, "nssm", 0.03, "distill-map.h5")
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(config))
    out = subprocess.run([sys.executable, str(REPO / "scripts" / "summary.py"), "--config", str(tmp_path / "c.yaml"),
                          "--results", str(tmp_path / "results"), "--dataset", "toy"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "creature_A -> creature_B" in out.stdout and "0.030" in out.stdout


def test_a_pair_without_ground_truth_names_its_exported_map(tmp_path):
    pair = tmp_path / "mine" / "pairs" / "creature_A" / "creature_B"
    (pair / "export").mkdir(parents=True)
    (pair / "export" / "map.npz").write_bytes(b"")
    text = summary_text(tmp_path, {"mine": [("creature_A", "creature_B")]})
    assert f"map in the input files' numbering: {pair / 'export'}/ map_A_to_B.txt, map_A_to_B.vts, map.npz" in text
    assert "no evaluation" not in text
