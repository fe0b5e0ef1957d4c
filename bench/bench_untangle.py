"""What the repair of h's folds (refine_map.untangle) does to the final map, with h held fixed.

For pairs of a finished batch whose refine-map ran with ``untangle: true``, rebuilds the final h from the
artifact's weights and B's layout (cut-slim's, or refine-map's relayout, recomputed from the stored
refined correspondences and checked against the stored cones), reads the maps off h with and without
the repair, checks that the repaired ones are the stored maps bit for bit, and scores both with the
evaluator (Acc direct and symmetric, Bij, Inv 3D) beside the flips and overlaps in the square.

    python bench/bench_untangle.py --results /tmp/r/results --dataset faust_r --rows 0-11 \
        --out bench/results/untangle_faust_r.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchlib import command_line, commit, dev_rows, publish

REPO = Path(__file__).resolve().parents[1]


def both_maps(results: Path, dataset: str, src: str, tgt: str):
    from nssm.artifact import read_artifact
    from nssm.maps.distill import extract_maps, read_cut_side, stored_map_net
    from nssm.maps.refine import vertex_matches
    from nssm.stages.refine_map import relayout_b

    pair = results / dataset / "pairs" / src / tgt
    shapes = results / dataset / "shapes"
    a, b = read_artifact(shapes / src / "intake.h5", "intake"), read_artifact(shapes / tgt / "intake.h5", "intake")
    r = read_artifact(pair / "refine-map.h5", "refine-map")
    if "untangle_moved" not in r.attrs:
        raise SystemExit(f"{pair / 'refine-map.h5'}: made without refine_map.untangle; rerun refine-map first")
    cut_a, art_a = read_cut_side(pair / "cut-slim-A.h5")
    cut_b, art_b = read_cut_side(pair / "cut-slim-B.h5")
    if r.attrs["relayout_b"]:
        ref = {"vertex_ab": r["zoomout_vertex_ab"], "vertex_ba": r["zoomout_vertex_ba"],
               "accepted_ab": r.attrs["accepted_ab"], "accepted_ba": r.attrs["accepted_ba"]}
        matches = vertex_matches(ref["vertex_ab"], ref["vertex_ba"], a["faces"], b["faces"], ref["accepted_ab"],
                                 ref["accepted_ba"])
        cut_b, cones, _ = relayout_b(a["vertices"], a["faces"], b["vertices"], b["faces"], art_a, art_b, ref, matches,
                                     r.params.get("max_cone_move", float("inf")))
        if cones is None or not np.array_equal(cones, r["cones_b"]):
            raise SystemExit(f"{pair}: B's relayout does not reproduce the stored cones {r['cones_b'].tolist()}")
    h = stored_map_net(r)
    n_a, n_b = int(art_a["vertex_origin"].max()) + 1, int(art_b["vertex_origin"].max()) + 1
    raw = extract_maps(h, cut_a, cut_b, n_a, n_b)
    t0 = time.perf_counter()
    fixed = extract_maps(h, cut_a, cut_b, n_a, n_b, untangle_folds=True)
    seconds = time.perf_counter() - t0
    same = all(np.array_equal(fixed[k], r[k]) for k in ("map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary"))
    return a, b, raw, fixed, same, seconds


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--rows", required=True, help="0-based rows of the pair list: 0-11 or 0,1,46,47")
    parser.add_argument("--load", default="2 cores, this benchmark alone")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()

    from nssm.config import stage_params
    from nssm.evaluation.evaluate import evaluate_maps, load_ground_truth

    cfg, entry, chosen = dev_rows(args.dataset, args.rows)
    eval_params = stage_params(cfg, "evaluate", args.dataset)
    lines = [f"# The repair of h's folds (refine_map.untangle): {args.dataset}, rows {args.rows}", "",
             f"`{command_line()}` at commit {commit()}; load: {args.load}.", "",
             "The final h of each pair's refine-map artifact, its maps read off without the repair (`raw`) and with it "
             "(`untangled`, the stored maps: `stored` says whether they are reproduced bit for bit). Acc direct "
             "(sym); flips: mapped triangles of A with area <= 0 in the square; overlaps: vertices of B inside more "
             "than one mapped triangle; moved: A's cut vertices the repair placed again, and the largest move "
             "(square side 2); s: the repair's seconds.", "",
             "| row | half | pair | raw: Acc (sym) | Bij | Inv | flips | overlaps | untangled: Acc (sym) | Bij | Inv | flips "
             "| overlaps | moved (max) | s | stored |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    sums = {h: {"raw": [], "fixed": []} for h in ("tune", "report")}
    for i, half, src, tgt in chosen:
        a, b, raw, fixed, same, seconds = both_maps(args.results, args.dataset, src, tgt)
        truth = load_ground_truth(entry["adapter"], entry["root"], src, tgt, a, b)
        cells = []
        for name, maps in (("raw", raw), ("fixed", fixed)):
            e = evaluate_maps(a["vertices"], a["faces"], b["vertices"], b["faces"],
                              (maps["map_ab_face"], maps["map_ab_bary"]), (maps["map_ba_face"], maps["map_ba_bary"]),
                              truth, eval_params)["attrs"]
            sums[half][name].append((e["acc"], e["bij"], maps["n_flipped"]))
            cells.append(f"{e['acc']:.4f} ({e['acc_sym']:.4f}) | {e['bij']:.4f} | {e['inv']:.4f} | {maps['n_flipped']} "
                         f"| {maps['n_overlap']}")
        rep = fixed["untangle"]
        lines.append(f"| {i} | {half} | {src} -> {tgt} | {cells[0]} | {cells[1]} | {rep.moved} ({rep.max_displacement:.3f}) "
                     f"| {seconds:.1f} | {'yes' if same else 'NO'} |")
        print(lines[-1], flush=True)
    lines += ["", "| half | pairs | raw: Acc mean | Bij | flips (sum) | untangled: Acc mean | Bij | flips (sum) |",
              "|---|---|---|---|---|---|---|---|"]
    for half, s in sums.items():
        if s["raw"]:
            r, f = np.array(s["raw"]), np.array(s["fixed"])
            lines.append(f"| {half} | {len(r)} | {r[:, 0].mean():.4f} | {r[:, 1].mean():.4f} | {int(r[:, 2].sum())} "
                         f"| {f[:, 0].mean():.4f} | {f[:, 1].mean():.4f} | {int(f[:, 2].sum())} |")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
