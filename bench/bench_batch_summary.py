#!/usr/bin/env python
"""Summary of a batch's first half (views -> matches -> cones -> layouts) from its artifacts.

For every pair of the dataset's pair list whose artifacts exist under ``--results``:
* alignment: the align stage's shift against the ground truth's yaw (match_quality.ground_truth_yaw,
  a trimmed rigid fit about +Y through the dataset's correspondences), as exact (the grid step nearest to
  it) / off by one step / wrong, separately for rigidly related pairs and for twisted ones (the yaws of
  the height slices stray more than one step from the fit: faust_r's pose 8 turns feet and head ~100
  degrees apart, so no single yaw is right there);
* fuzzy-match quality against the ground truth (match_quality: geodesic error / sqrt(area));
* cone-selection (tau lowered?) and both cut+SLIM layouts (flips, Tutte fallback, the stage's checks).

    python bench/bench_batch_summary.py --results results --dataset faust_r [--out bench/results/x.md]

Prints a markdown report and writes it with the command line to ``--out``.
"""

import argparse
import json
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

from benchlib import command_line, publish

import numpy as np
import yaml

from nssm.artifact import read_artifact
from nssm.config import validate_config
from nssm.data.datasets import read_pairs
from nssm.evaluation.evaluate import load_ground_truth
from nssm.matching.matches import yaw_difference_deg
from match_quality import (
    ground_truth_yaw,
    ground_truth_yaw_spread,
    nearest_shift,
    pair_match_quality,
    yaw_error_deg,
)


def truth_yaw(results, dataset, adapter, root, src, tgt):
    """(yaw of B relative to A from the ground truth, spread over height slices), degrees."""
    base = results / dataset / "shapes"
    a = read_artifact(base / src / "intake.h5", "intake")
    b = read_artifact(base / tgt / "intake.h5", "intake")
    truth = load_ground_truth(adapter, root, src, tgt, a, b)
    yaw = ground_truth_yaw(a["vertices"], b["vertices"], truth.x, truth.y)
    return yaw, ground_truth_yaw_spread(a["vertices"], b["vertices"], truth.x, truth.y, yaw)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=Path("results"))
    ap.add_argument("--dataset", default="faust_r")
    ap.add_argument("--config", type=Path, default=REPO / "config.yaml")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    t0 = time.perf_counter()
    config = validate_config(yaml.safe_load(args.config.read_text()))
    entry = config["datasets"][args.dataset]
    root = Path(entry["root"]) if Path(entry["root"]).is_absolute() else REPO / entry["root"]
    pairs_path = Path(entry["pairs"]) if Path(entry["pairs"]).is_absolute() else REPO / entry["pairs"]
    pairs = read_pairs(pairs_path, 0)
    res = args.results / args.dataset / "pairs"
    align_rows, quality, layout = [], [], []
    missing = {"align": 0, "lift-matches": 0, "cut-slim": 0}
    n_yaw = None
    for src, tgt in pairs:
        d = res / src / tgt
        if (d / "align.h5").exists():
            a = read_artifact(d / "align.h5", "align")
            n_yaw = len(a["scores"])
            step = 360.0 / n_yaw
            yaw, spread = truth_yaw(args.results, args.dataset, entry["adapter"], root, src, tgt)
            shift = int(a.attrs["shift"])
            error = yaw_error_deg(shift, n_yaw, yaw)
            kind = ("exact" if shift == nearest_shift(yaw, n_yaw) else
                    "off-by-one" if error <= 1.5 * step else "wrong")
            refined = a.attrs.get("yaw_refined_deg")
            refined_error = None if refined is None else yaw_difference_deg(float(refined), yaw)
            align_rows.append((src, tgt, shift, kind, float(a.attrs["margin"]), yaw, spread, error, refined_error,
                               str(a.attrs.get("method", "views"))))
        else:
            missing["align"] += 1
        if (d / "lift-matches.h5").exists():
            q = pair_match_quality(args.results, args.dataset, entry["adapter"], root, src, tgt)
            quality.append((src, tgt, q))
        else:
            missing["lift-matches"] += 1
        if (d / "cut-slim-A.h5").exists() and (d / "cut-slim-B.h5").exists():
            cones = read_artifact(d / "cone-selection.h5", "cone-selection", fields=[]).attrs
            for side in "AB":
                c = read_artifact(d / f"cut-slim-{side}.h5", "cut-slim", fields=[]).attrs
                rep = json.loads(c["report_json"])
                valid = (rep["n_flipped"] == 0 and rep["boundary_max_error"] <= 1e-12
                         and rep["corner_max_error"] <= 1e-12 and rep["twin_max_error"] <= 1e-9)
                layout.append((src, tgt, side, int(c["n_flipped"]), bool(c["fallback"]), valid,
                               bool(cones["tau_lowered"]), float(rep["min_signed_area"])))
        else:
            missing["cut-slim"] += 1

    out = [f"# Batch summary: {args.dataset} ({len(pairs)} pairs in the list)", "", "```",
           command_line(), "```", ""]
    out += [f"## Alignment ({len(align_rows)} pairs, {n_yaw} yaw steps; method "
            f"{', '.join(sorted({r[9] for r in align_rows}))})", "",
            "Truth: the ground truth's trimmed rigid yaw. Rigid pairs: every height slice's yaw within one step of it; "
            "twisted: not (no single yaw is right).", "",
            "| pairs | n | exact | off by one step | wrong | fraction exact | fraction within one step | "
            "median error (deg) | median error of the refined yaw (deg) |", "|---|---|---|---|---|---|---|---|---|"]
    for label, rows in (("all", align_rows), ("rigid", [r for r in align_rows if r[6] <= 360.0 / n_yaw]),
                        ("twisted", [r for r in align_rows if r[6] > 360.0 / n_yaw])):
        if not rows:
            continue
        kinds = {k: sum(r[3] == k for r in rows) for k in ("exact", "off-by-one", "wrong")}
        refined = [r[8] for r in rows if r[8] is not None]
        out.append(f"| {label} | {len(rows)} | {kinds['exact']} | {kinds['off-by-one']} | {kinds['wrong']} | "
                   f"{kinds['exact'] / len(rows):.3f} | {(kinds['exact'] + kinds['off-by-one']) / len(rows):.3f} | "
                   f"{np.median([r[7] for r in rows]):.1f} | "
                   f"{np.median(refined) if refined else float('nan'):.1f} |")
    out += ["", "Not exact (pair: shift found, truth yaw, slice spread, error):", ""]
    out += [f"- {s}-{t}: {sh} ({k}; truth {y:.1f} deg, spread {sp:.0f}, error {e:.1f}, margin {m:.3f})"
            for s, t, sh, k, m, y, sp, e, _, _ in align_rows if k != "exact"]
    out.append("")
    exact_pairs = {(r[0], r[1]) for r in align_rows if r[3] == "exact"}
    if quality:
        means = np.array([q["mean"] for _, _, q in quality])
        exact = np.array([(s, t) in exact_pairs for s, t, _ in quality])
        out += [f"## Fuzzy-match quality ({len(quality)} pairs; geodesic error / sqrt(area))", "",
                "| pairs | mean of pair means | median of pair means | mean, exactly aligned pairs | mean, others | "
                "matches per pair (median) | share <= 0.05 (mean) | share <= 0.1 (mean) | mean, mutual matches only | "
                "mean over source faces (paper's face-wise rule) |", "|---|---|---|---|---|---|---|---|---|---|",
                f"| {len(quality)} | {means.mean():.4f} | {np.median(means):.4f} | "
                f"{means[exact].mean() if exact.any() else float('nan'):.4f} | "
                f"{means[~exact].mean() if (~exact).any() else float('nan'):.4f} | "
                f"{int(np.median([q['n'] for _, _, q in quality]))} | "
                f"{np.mean([q['le_0.05'] for _, _, q in quality]):.3f} | "
                f"{np.mean([q['le_0.1'] for _, _, q in quality]):.3f} | "
                f"{np.mean([q['mutual_mean'] for _, _, q in quality]):.4f} | "
                f"{np.mean([q['face_mean'] for _, _, q in quality]):.4f} |", ""]
    if layout:
        n = len(layout)
        out += [f"## Cones and cut+SLIM layouts ({n // 2} pairs, {n} sides)", "",
                "| sides | flip-free | valid square layout (stage checks) | Tutte fallback | pairs with tau lowered | "
                "smallest UV triangle |", "|---|---|---|---|---|---|",
                f"| {n} | {sum(r[3] == 0 for r in layout)} | {sum(r[5] for r in layout)} | {sum(r[4] for r in layout)} | "
                f"{sum(r[6] for r in layout) // 2} | {min(r[7] for r in layout):.3g} |", ""]
    out += [f"Missing (not computed or failed): {missing}. {time.perf_counter() - t0:.0f} s.", ""]
    if quality:
        out += ["## Per pair", "", "| pair | shift | matches | mean error | <= 0.1 |", "|---|---|---|---|---|"]
        out += [f"| {s} -> {t} | {q['shift']} | {q['n']} | {q['mean']:.3f} | {q['le_0.1']:.2f} |" for s, t, q in quality]
    publish(out, args.out)


if __name__ == "__main__":
    main()
