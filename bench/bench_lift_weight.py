"""How much the body landmarks should weigh in lift-matches' descriptors (``lift_matches.landmark_weight``), judged
by the fuzzy matches' error against the ground truth.

For each pair of the chosen rows of a finished results folder, the matches are recomputed in-process for every
weight (the pair's own align artifact and the shapes' renders and features: only the descriptors differ) and each
match is scored by the distance (Euclidean, / sqrt(area of B)) between its point on B and the ground truth's image
of its point on A (the nearest ground-truth point of A). Reported per weight: the mean and median error, the
mutual matches' median, and the share of matches off by more than 0.2. The maps themselves are not rerun.

    python bench/bench_lift_weight.py --dataset tosca_noniso --rows 0-94 --results /tmp/r --weights 0,1,2,4 --out bench/results/lift_weight_tosca_noniso.md

No timing is recorded, so the load does not matter.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from benchlib import REPO, command_line, commit, dev_rows, publish

sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--rows", required=True, help="0-based rows of the pair list: 0-16 or 0,3,7")
    ap.add_argument("--results", type=Path, required=True, help="the results folder of a finished run")
    ap.add_argument("--weights", default="0,1,2,4", help="comma-separated landmark weights")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    from bench_landmarks import pair_with_truth, point_errors

    from nssm.artifact import read_artifact
    from nssm.config import stage_params
    from nssm.matching.matches import lift_matches, read_views
    from nssm.views.pose import landmark_block, shared_columns

    weights = [float(w) for w in args.weights.split(",")]
    cfg, entry, chosen = dev_rows(args.dataset, args.rows)
    params = stage_params(cfg, "lift_matches", args.dataset)
    base = args.results / args.dataset
    chosen = [c for c in chosen if (base / "pairs" / c[2] / c[3] / "align.h5").exists()]
    if not chosen:
        sys.exit(f"no pair of rows {args.rows} has an align artifact under {base}")
    cells = " | ".join(f"w {w:g}: mean / median / mutual median / > 0.2" for w in weights)
    lines = [f"# lift-matches landmark weight on {args.dataset}, rows {','.join(str(c[0]) for c in chosen)}", "",
             f"`{command_line()}` at commit {commit()}; the configured weight is {params['landmark_weight']:g}.", "",
             __doc__.split("\n\n")[1].replace("\n", " "), "",
             f"| row | half | pair | shared landmarks | {cells} |", "|---|---|---|---|" + "---|" * len(weights)]
    stats = {(h, w): [] for h in ("tune", "report") for w in weights}
    for row, half, src, tgt in chosen:
        shapes, pair = base / "shapes", base / "pairs" / src / tgt
        ia, ib, fa, fb, gx, gy, sqrt_area = pair_with_truth(args.dataset, Path(entry["root"]), base, src, tgt)
        va, vb = read_views(shapes / src / "render-views.h5"), read_views(shapes / tgt / "render-views.h5")
        VA, FA, VB, FB = ia["vertices"], ia["faces"], ib["vertices"], ib["faces"]
        shift = int(read_artifact(pair / "align.h5", "align").attrs["shift"])
        rule = fa["foreground_rule"] if params["foreground_only"] else "coverage"
        columns = shared_columns(fa, fb)
        row_cells = []
        for w in weights:
            extra = {}
            if w > 0 and len(columns):
                extra = {"extra_a": landmark_block(fa["patch_landmark"], columns, w),
                         "extra_b": landmark_block(fb["patch_landmark"], columns, w)}
            m = lift_matches((VA, FA), (VB, FB), va, vb, fa, fb, shift, rule, 0.05, progress=False, **extra)
            err = point_errors(np.einsum("kj,kjd->kd", m["src_bary"], VA[FA[m["src_face"]]]),
                               np.einsum("kj,kjd->kd", m["tgt_bary"], VB[FB[m["tgt_face"]]]),
                               None, VA, VB, gx, gy, sqrt_area)
            s = (err.mean(), np.median(err), np.median(err[m["mutual"]]), (err > 0.2).mean())
            stats[(half, w)].append(s)
            row_cells.append(" / ".join(f"{v:.3f}" for v in s))
        lines.append(f"| {row} | {half} | {src} -> {tgt} | {len(columns)} | " + " | ".join(row_cells) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    lines += ["", "## Means over the pairs", "", "| half | pairs | " + " | ".join(f"w {w:g}" for w in weights) + " |",
              "|---|---|" + "---|" * len(weights)]
    for half in ("tune", "report"):
        n = len(stats[(half, weights[0])])
        if n:
            lines.append(f"| {half} | {n} | " + " | ".join(
                " / ".join(f"{v:.3f}" for v in np.mean(stats[(half, w)], axis=0)) for w in weights) + " |")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
