#!/usr/bin/env python
"""Summary of a batch's first half (views -> matches -> cones -> layouts) from its artifacts.

For every pair of the dataset's pair list whose artifacts exist under ``--results``:
* alignment: the align stage's shift against ``--expected-shift`` (FAUST registrations share one
  pose frame: 0), as exact / off by one yaw step / wrong;
* fuzzy-match quality against the ground truth (nssm.match_quality: geodesic error / sqrt(area));
* cone-selection (tau lowered?) and both cut+SLIM layouts (flips, Tutte fallback, the stage's checks).

    python bench/bench_batch_summary.py --results results --dataset faust_r [--out bench/results/x.md]

Prints a markdown report and writes it with the command line to ``--out``.
"""

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from nssm.artifact import read_artifact  # noqa: E402
from nssm.config import validate_config  # noqa: E402
from nssm.datasets import read_pairs  # noqa: E402
from nssm.match_quality import pair_match_quality  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=Path("results"))
    ap.add_argument("--dataset", default="faust_r")
    ap.add_argument("--config", type=Path, default=REPO / "config.yaml")
    ap.add_argument("--expected-shift", type=int, default=0)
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
            delta = (int(a.attrs["shift"]) - args.expected_shift) % n_yaw
            kind = "exact" if delta == 0 else ("off-by-one" if delta in (1, n_yaw - 1) else "wrong")
            align_rows.append((src, tgt, int(a.attrs["shift"]), kind, float(a.attrs["margin"])))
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
           "python " + " ".join(shlex.quote(a) for a in sys.argv), "```", ""]
    kinds = {k: sum(r[3] == k for r in align_rows) for k in ("exact", "off-by-one", "wrong")}
    out += [f"## Alignment ({len(align_rows)} pairs, expected shift {args.expected_shift} of {n_yaw})", "",
            "| exact | off by one step | wrong | fraction exact | fraction within one step |", "|---|---|---|---|---|",
            f"| {kinds['exact']} | {kinds['off-by-one']} | {kinds['wrong']} | "
            f"{kinds['exact'] / max(len(align_rows), 1):.3f} | "
            f"{(kinds['exact'] + kinds['off-by-one']) / max(len(align_rows), 1):.3f} |", "",
            "Not exact: " + ", ".join(f"{s}-{t}: {sh} ({k}, margin {m:.3f})" for s, t, sh, k, m in align_rows
                                      if k != "exact"), ""]
    if quality:
        means = np.array([q["mean"] for _, _, q in quality])
        exact = np.array([q["shift"] == args.expected_shift for _, _, q in quality])
        out += [f"## Fuzzy-match quality ({len(quality)} pairs; geodesic error / sqrt(area))", "",
                "| pairs | mean of pair means | median of pair means | mean, exactly aligned pairs | mean, others | "
                "matches per pair (median) | share <= 0.05 (mean) | share <= 0.1 (mean) |", "|---|---|---|---|---|---|---|---|",
                f"| {len(quality)} | {means.mean():.4f} | {np.median(means):.4f} | "
                f"{means[exact].mean() if exact.any() else float('nan'):.4f} | "
                f"{means[~exact].mean() if (~exact).any() else float('nan'):.4f} | "
                f"{int(np.median([q['n'] for _, _, q in quality]))} | "
                f"{np.mean([q['le_0.05'] for _, _, q in quality]):.3f} | "
                f"{np.mean([q['le_0.1'] for _, _, q in quality]):.3f} |", ""]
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
    text = "\n".join(out) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
