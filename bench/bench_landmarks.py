"""What the body landmarks (vit_features.landmarks, MediaPipe's pose model) are worth, judged by the ground truth.

For each pair of the chosen rows of a finished results folder (vit-features, align and lift-matches run with
landmarks on):

* **landmarks**: how many are usable on A, on B and on both; for the shared ones, the distance (Euclidean,
  / sqrt(area of B)) between B's landmark and the ground truth's image of A's, median and largest; and
  **sided**: of the shared left/right landmarks, how many lie nearer their own name's image than their twin's
  (a model that swapped left and right would score 0);
* **matches**: the mean and median error (the same distance) of the fuzzy matches lift-matches stored, and of
  the matches recomputed in-process with ``lift_matches.landmark_weight: 0`` (the same align artifact: only
  the descriptors differ).

    python bench/bench_landmarks.py --dataset tosca_noniso --rows 0,1,46,47 --results /tmp/rT --out bench/results/landmarks_tosca_noniso.md

No timing is recorded, so the load does not matter.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from benchlib import REPO, command_line, commit, dev_rows, publish

sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))


def point_errors(src_xyz, tgt_xyz, ia, VA, VB, gx, gy, sqrt_area):
    """Distance of each target point to the ground truth's image of its source point (nearest GT point of A)."""
    from scipy.spatial import cKDTree

    _, j = cKDTree(VA[gx]).query(src_xyz)
    return np.linalg.norm(VB[gy[j]] - tgt_xyz, axis=1) / sqrt_area


def pair_with_truth(dataset: str, root: Path, base: Path, src: str, tgt: str):
    """A finished pair's intake and vit-features artifacts and its ground truth in intake numbering:
    ``(intake_a, intake_b, features_a, features_b, gx, gy, sqrt(area of B))``."""
    from bench_up_match import ground_truth_ids

    from nssm.artifact import read_artifact
    from nssm.matching.matches import read_features

    shapes = base / "shapes"
    ia, ib = (read_artifact(shapes / s / "intake.h5", "intake") for s in (src, tgt))
    fa, fb = read_features(shapes / src / "vit-features.h5"), read_features(shapes / tgt / "vit-features.h5")
    x_ids, y_ids = ground_truth_ids(dataset, root, src, tgt)
    gx, gy = ia["vertex_from_input"][x_ids], ib["vertex_from_input"][y_ids]
    ok = (gx >= 0) & (gy >= 0)
    return ia, ib, fa, fb, gx[ok], gy[ok], float(np.sqrt(ib.attrs["area"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--rows", required=True, help="0-based rows of the pair list: 0-16 or 0,3,7")
    ap.add_argument("--results", type=Path, required=True, help="the results folder of a finished run")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    from nssm.artifact import read_artifact
    from nssm.config import stage_params
    from nssm.matching.matches import lift_matches, read_views
    from nssm.views.pose import LANDMARK_NAMES, USED

    cfg, entry, chosen = dev_rows(args.dataset, args.rows)
    fg_params = stage_params(cfg, "lift_matches", args.dataset)
    base = args.results / args.dataset
    names = [LANDMARK_NAMES[k] for k in USED]
    lines = [f"# Body landmarks on {args.dataset}, rows {args.rows}", "",
             f"`{command_line()}` at commit {commit()}.", "",
             __doc__.split("\n\n")[1].replace("\n", " "), "",
             "| row | half | pair | usable A / B / both | landmark error median (max) | sided | matches (stored, with landmarks) mean / median | matches without landmarks mean / median |",
             "|---|---|---|---|---|---|---|---|"]
    summary = {"with": [], "without": [], "lm": []}
    for row, half, src, tgt in chosen:
        shapes, pair = base / "shapes", base / "pairs" / src / tgt
        ia, ib, fa, fb, gx, gy, sqrt_area = pair_with_truth(args.dataset, Path(entry["root"]), base, src, tgt)
        VA, FA, VB, FB = ia["vertices"], ia["faces"], ib["vertices"], ib["faces"]

        def xyz(V, F, face, bary):
            return np.einsum("kj,kjd->kd", bary, V[F[face]])

        ua, ub = np.asarray(fa["landmark_usable"], bool), np.asarray(fb["landmark_usable"], bool)
        shared = np.flatnonzero(ua & ub)
        cell_lm, sided_cell = "-", "-"
        if len(shared):
            pa = xyz(VA, FA, fa["landmark_face"][shared], fa["landmark_bary"][shared])
            pb_all = xyz(VB, FB, np.maximum(fb["landmark_face"], 0), np.nan_to_num(fb["landmark_bary"]))
            err = point_errors(pa, pb_all[shared], None, VA, VB, gx, gy, sqrt_area)
            summary["lm"].append(np.median(err))
            cell_lm = f"{np.median(err):.3f} ({err.max():.3f})"
            sided = total = 0
            for i, slot in enumerate(shared):
                name = names[slot]
                twin = name.replace("left", "right") if "left" in name else name.replace("right", "left")
                if twin == name or not ub[names.index(twin)]:
                    continue
                image_err_twin = point_errors(pa[i:i + 1], pb_all[[names.index(twin)]], None, VA, VB, gx, gy, sqrt_area)[0]
                total += 1
                sided += err[i] < image_err_twin
            sided_cell = f"{sided} / {total}"
        stored = read_artifact(pair / "lift-matches.h5", "lift-matches")
        e_with = point_errors(xyz(VA, FA, stored["src_face"], stored["src_bary"]),
                              xyz(VB, FB, stored["tgt_face"], stored["tgt_bary"]), None, VA, VB, gx, gy, sqrt_area)
        align = read_artifact(pair / "align.h5", "align")
        rule = fa["foreground_rule"] if fg_params["foreground_only"] else "coverage"
        plain = lift_matches((VA, FA), (VB, FB), read_views(shapes / src / "render-views.h5"),
                             read_views(shapes / tgt / "render-views.h5"), fa, fb, int(align.attrs["shift"]), rule,
                             0.05, progress=False)
        e_without = point_errors(xyz(VA, FA, plain["src_face"], plain["src_bary"]),
                                 xyz(VB, FB, plain["tgt_face"], plain["tgt_bary"]), None, VA, VB, gx, gy, sqrt_area)
        summary["with"].append(e_with.mean())
        summary["without"].append(e_without.mean())
        lines.append(f"| {row} | {half} | {src} -> {tgt} | {int(ua.sum())} / {int(ub.sum())} / {len(shared)} | {cell_lm} | "
                     f"{sided_cell} | {e_with.mean():.3f} / {np.median(e_with):.3f} | "
                     f"{e_without.mean():.3f} / {np.median(e_without):.3f} |")
    lines += ["", f"Mean over the {len(chosen)} pairs: matches with landmarks {np.mean(summary['with']):.3f}, without "
              f"{np.mean(summary['without']):.3f}; median landmark error {np.mean(summary['lm']) if summary['lm'] else float('nan'):.3f} "
              f"(mean over the pairs with shared landmarks: {len(summary['lm'])})."]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
