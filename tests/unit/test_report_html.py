"""The HTML batch report: tables, curves, thumbnails, the resolved config, failed pairs with their errors."""

import re
import subprocess
import sys
import textwrap

import numpy as np
import yaml

from nssm.artifact import write_artifact
from nssm.config import validate_config
from nssm.data.meshio import write_off
from nssm.report.html import log_error, pair_failure, write_report

from conftest import REPO, copy_workflow, icosphere

PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000"
                    "1f15c4890000000d49444154789c6360000002000154a24f5d0000000049454e44ae426082")


def _evaluate(path, acc, bij=0.01, inv=0.0, sym=True):
    k, t = 8, 11
    errors = np.linspace(0, 2 * acc, k)
    thresholds = np.linspace(0, 0.5, t)
    arrays = {
        "gt_source_vertex": np.arange(k), "gt_target_vertex": np.arange(k), "errors": errors,
        "curve_thresholds": thresholds, "curve": (errors[:, None] <= thresholds).mean(0),
        "bij_errors": np.full(5, bij), "flipped": np.zeros(6, dtype=bool),
    }
    if sym:
        arrays["errors_sym"] = errors / 2
        arrays["curve_sym"] = (errors[:, None] / 2 <= thresholds).mean(0)
    attrs = {"acc": acc, "acc_sym": acc / 2 if sym else float("nan"), "bij": bij, "inv": inv, "n_gt_rows": k,
             "n_gt_rows_dropped": 0, "method": "x"}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_artifact(path, "evaluate", arrays, params={}, attrs=attrs)


def _config(tmp_path, pairs):
    (tmp_path / "pairs.txt").write_text("".join(f"{s}\t{t}\n" for s, t in pairs))
    # refine_map off: nssm is then the only one of our methods (with it, nssm_distill gets a column too)
    return validate_config({"run": "d", "results": str(tmp_path / "results"), "baselines": ["zoomout", "icp", "bim"],
                            "refine_map": {"enabled": False},
                            "datasets": {"d": {"adapter": "toy", "root": str(tmp_path),
                                               "pairs": str(tmp_path / "pairs.txt")}}})


def test_log_errors_are_the_specific_line(tmp_path):
    log = tmp_path / "x.log"
    log.write_text("2026 INFO starting\nerror: stage cut-slim failed: a.off: the cut is not a disk -- rerun\n")
    assert log_error(log) == "stage cut-slim failed: a.off: the cut is not a disk -- rerun"
    log.write_text("Traceback (most recent call last):\n  File x\nValueError: bad shape (3,)\n")
    assert log_error(log) == "ValueError: bad shape (3,)"
    log.write_text("INFO all fine\n")
    assert log_error(log) is None and log_error(tmp_path / "none.log") is None


def test_report_has_rows_curves_thumbnails_config_and_failed_pairs(tmp_path):
    config = _config(tmp_path, [("a", "b"), ("c", "d")])
    res = tmp_path / "results" / "d"
    _evaluate(res / "pairs/a/b/evaluate-nssm.h5", 0.04)
    _evaluate(res / "pairs/a/b/evaluate-zoomout.h5", 0.08, bij=0.2, inv=0.1)
    _evaluate(res / "pairs/c/d/evaluate-zoomout.h5", 0.12, sym=False)
    for name in ("transfer.png", "cones_cut_A.png"):
        (res / "pairs/a/b/figures").mkdir(parents=True, exist_ok=True)
        (res / "pairs/a/b/figures" / name).write_bytes(PNG)
    bench = res / "benchmarks/pairs/a/b"
    bench.mkdir(parents=True)
    (bench / "distill-map.tsv").write_text("s\th:m:s\n132.4\t0:02:12\n")
    (bench / "baseline-zoomout.tsv").write_text("s\th:m:s\n54.5\t0:00:54\n")
    # pair c -> d: ours failed in cut-slim-A (its log says why); ICP never ran for either pair
    for stage in ("align", "lift-matches", "cone-selection"):
        (res / "pairs/c/d" / f"{stage}.h5").write_bytes(b"x")
    (res / "logs/pairs/c/d").mkdir(parents=True)
    (res / "logs/pairs/c/d/cut-slim-A.log").write_text(
        "INFO cutting\nerror: stage cut-slim failed: the cut through cones 3, 9, 12 does not open c into a disk\n")
    out = tmp_path / "results" / "bench" / "d.html"
    write_report(tmp_path / "results", config, out, REPO)
    text = out.read_text()
    assert text.count('<tr class="pair">') == 2
    row_ab = re.search(r'<tr class="pair"><td>a -&gt; b</td>(.*?)</tr>', text).group(1)
    assert "<td>0.040</td><td>0.020</td><td>0.010</td><td>0.000</td>" in row_ab  # nssm Acc, Acc_sym, Bij, Inv
    assert "<td>0.080</td><td>0.040</td><td>0.200</td><td>0.100</td>" in row_ab  # zoomout
    assert row_ab.count('class="failed"') == 1  # icp
    row_cd = re.search(r'<tr class="pair"><td>c -&gt; d</td>(.*?)</tr>', text).group(1)
    assert row_cd.count('class="failed"') == 2 and "<td>0.120</td><td>-</td>" in row_cd
    # thumbnails link the pair's figures relative to the page; the curves are embedded
    assert 'src="../d/pairs/a/b/figures/transfer.png"' in text and "cones_cut_A.png" in text
    assert "cones_cut_B.png" not in text
    assert text.count("data:image/png;base64,") == 1
    # per-dataset means: nssm 1/2 pairs, zoomout 2/2 with the mean Acc 0.100
    assert re.search(r"<tr><td>nssm</td><td>1/2</td><td>0.040</td>", text)
    assert re.search(r"<tr><td>zoomout</td><td>2/2</td><td>0.100</td>", text)
    assert "<tr><td>distill-map</td><td>1</td><td>132.400</td>" in text
    # failures: the specific error of the stage that failed, and what never ran
    assert "c -&gt; d</b> (nssm): <code>cut-slim-A (c/d): stage cut-slim failed: the cut through cones 3, 9, 12" in text
    assert "(icp): <code>not run: shapes/a/intake.h5 is missing" in text
    # the exact resolved config, bim dropped for this toy dataset
    assert "baseline_icp:" in text and "max_iterations: 50" in text
    assert "<th colspan=\"4\">bim</th>" not in text
    assert yaml.safe_load(text.split("<pre>")[1].split("</pre>")[0].replace("&#x27;", "'"))["run"] == "d"
    # one self-contained file on request
    write_report(tmp_path / "results", config, out, REPO, embed_figures=True)
    assert out.read_text().count("data:image/png;base64,") == 1 + 2 * 2  # curves + 2 thumbnails (link and image)


def test_pair_failure_prefers_the_first_failed_stage(tmp_path):
    base = tmp_path
    (base / "logs/shapes/b").mkdir(parents=True)
    (base / "logs/shapes/b/intake.log").write_text("error: stage intake failed: b.off: the mesh has genus 3\n")
    (base / "shapes/a").mkdir(parents=True)
    (base / "shapes/a/intake.h5").write_bytes(b"x")
    assert pair_failure(base, "a", "b", "zoomout") == "intake (b): stage intake failed: b.off: the mesh has genus 3"


FAKE = textwrap.dedent(
    """
    # Test double: evaluate writes a real evaluate artifact, distill-map fails for the pair s2 -> s1.
    import json, sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    args = sys.argv[1:]
    out = Path(args[args.index("--out") + 1])
    name = Path(__file__).stem
    if name == "distill-map" and "s2/s1" in str(out) and not Path("fixed").exists():
        print("error: stage distill-map failed: synthetic failure of s2 -> s1 for the test", file=sys.stderr)
        sys.exit(2)
    if name == "evaluate":
        import numpy as np
        from nssm.artifact import write_artifact
        t = np.linspace(0, 0.5, 11)
        write_artifact(out, "evaluate", {"gt_source_vertex": np.arange(3), "gt_target_vertex": np.arange(3),
                       "errors": np.full(3, 0.05), "curve_thresholds": t, "curve": (t >= 0.05).astype(float),
                       "bij_errors": np.zeros(4), "flipped": np.zeros(5, dtype=bool)}, params={},
                       attrs={"acc": 0.05, "acc_sym": float("nan"), "bij": 0.0, "inv": 0.0, "n_gt_rows": 3,
                              "n_gt_rows_dropped": 0, "method": "x"})
    else:
        out.write_text(json.dumps(args))
    """
)


def test_report_target_writes_the_page_even_when_a_pair_fails(tmp_path):
    root = tmp_path / "wf"
    root.mkdir()
    copy_workflow(root, lambda name: FAKE)
    meshes = root / "meshes"
    meshes.mkdir()
    for name, sub in (("s1", 1), ("s2", 2)):
        write_off(meshes / f"{name}.off", *icosphere(sub))
    (meshes / "pairs.txt").write_text("s1\ts2\ns2\ts1\n")
    for pair in ("s1_to_s2", "s2_to_s1"):
        (meshes / f"{pair}.gt.txt").write_text("# placeholder\n")
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    config["datasets"] = {"toy": {"adapter": "toy", "root": "meshes", "pairs": "meshes/pairs.txt"}}
    (root / "config.yaml").write_text(yaml.safe_dump(config))

    def run():
        return subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "--keep-going", "report"], cwd=root,
                              capture_output=True, text=True)

    proc = run()
    assert proc.returncode != 0
    page = root / "results" / "bench" / "toy.html"
    text = page.read_text()
    assert text.count('<tr class="pair">') == 2
    assert "synthetic failure of s2 -&gt; s1 for the test" in text
    assert yaml.safe_load((root / "results/bench/toy.config.yaml").read_text())["datasets"]["toy"]["root"] == "meshes"
    (root / "fixed").write_text("")
    proc = run()
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = page.read_text()
    assert "Failed pairs" not in text and text.count("<td>0.050</td>") >= 6  # 2 pairs x nssm, zoomout, icp


def test_diagnostics_of_our_map_per_pair_with_its_loss_curve_and_file(tmp_path):
    config = _config(tmp_path, [("a", "b")])
    pair = tmp_path / "results" / "d" / "pairs" / "a" / "b"
    _evaluate(pair / "evaluate-nssm.h5", 0.04)
    face, bary = np.zeros(3, dtype=np.int64), np.full((3, 3), 1.0 / 3.0)
    loss = {f"loss_{t}": np.geomspace(1.0, 1e-3, 50) for t in ("matches", "fold", "cones", "seamless", "smooth", "total")}
    write_artifact(pair / "distill-map.h5", "distill-map",
                   {"map_ab_face": face, "map_ab_bary": bary, "map_ba_face": face, "map_ba_bary": bary, **loss,
                    "remaining_matches": np.array([True, True, False, True]), "mapped_uv_a": np.zeros((4, 2)),
                    "h_weights": np.zeros(7, dtype=np.float32)}, params={},
                   attrs={"n_flipped": 2, "n_overlap": 5, "n_unlocated": 1, "n_warped": 0, "surface": "pl",
                          "iterations": 50, "train_seconds": 1.0, "h_config_json": "{}"})
    write_artifact(pair / "align.h5", "align", {"scores": np.arange(4.0)}, params={},
                   attrs={"shift": 1, "n_yaw": 4, "yaw_deg_of_b": 270.0, "margin": 1.5, "backend": "embedded",
                          "method": "surface", "yaw_refined_deg": 268.25})
    out = tmp_path / "results" / "bench" / "d.html"
    write_report(tmp_path / "results", config, out, REPO)
    text = out.read_text()
    row = re.search(r"<h3>Our map per pair: diagnostics</h3>.*?<tr><td>a -&gt; b</td>(.*?)</tr>", text, re.S).group(1)
    assert "<td>distill-map</td><td>2</td><td>5</td><td>1</td><td>-</td><td>3 of 4</td><td>268.2</td>" in row
    assert "<svg" in row and "over 50 iterations" in row  # distill-map's loss curve
    assert 'href="../d/pairs/a/b/distill-map.h5"' in row
