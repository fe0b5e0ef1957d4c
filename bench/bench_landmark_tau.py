"""Which dev rows get other cones at another ``cone_selection.landmark_tau``, without running the pairs.

A change of ``landmark_tau`` alters only the pairs whose landmark cones it changes; the others' maps are the same
bit for bit. This runs cone-selection's own choice (:func:`nssm.stages.cone_selection.pair_cones`: the stage's
``select_cones`` call with its layout check) at two values on each row's intake and vit-features artifacts (and its
lift-matches where the pair ran: the landmark path does not read them, the fallbacks do), and prints per row the
selection and landmarks at both and whether the cones differ. Those rows are the ones to rerun.

    python bench/bench_landmark_tau.py --dataset faust_r --rows 0-19 --shapes /tmp/res/faust_r/shapes \
        --pairs /tmp/res/faust_r/pairs --values 0.3 0.5 --out bench/results/landmark_tau_rows_faust_r.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from benchlib import REPO, command_line, commit, dev_rows, publish


def cones_at(a, b, features_a, features_b, matches, value, cfg):
    from nssm.stages.cone_selection import pair_cones, shared_landmarks
    from nssm.views.pose import LANDMARK_NAMES, USED

    pairs, columns = shared_landmarks(features_a, features_b, a, b)
    if matches is None:
        if pairs is None:
            return "no landmarks and no matches", [], None
        matches = (np.asarray(pairs[0]), np.asarray(pairs[1]))
    c = pair_cones(a, b, matches[0], matches[1], pairs, dict(cfg, landmark_tau=value))
    names = sorted(LANDMARK_NAMES[USED[columns[i]]] for i in c.landmarks)
    return c.selection.split(" ")[0], names, tuple(sorted(int(v) for v in c.vertices_a)) + tuple(sorted(int(v) for v in c.vertices_b))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--rows", required=True)
    ap.add_argument("--shapes", type=Path, required=True, help="a results folder's <dataset>/shapes")
    ap.add_argument("--pairs", type=Path, help="its <dataset>/pairs (lift-matches, where the pair ran)")
    ap.add_argument("--values", type=float, nargs=2, default=[0.3, 0.5])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    from nssm.artifact import read_artifact
    from nssm.config import stage_params

    cfg_all, _, chosen = dev_rows(args.dataset, args.rows)
    cfg = stage_params(cfg_all, "cone_selection", args.dataset)
    lines = [f"# Cones at cone_selection.landmark_tau {args.values[0]} and {args.values[1]}: {args.dataset}, rows {args.rows}",
             "", f"`{command_line()}` at commit {commit()}.", "",
             "| row | half | pair | at " + f"{args.values[0]} | at {args.values[1]} | cones |", "|---|---|---|---|---|---|"]
    changed = []
    for row, half, s, t in chosen:
        fa, fb = args.shapes / s / "vit-features.h5", args.shapes / t / "vit-features.h5"
        if not (fa.exists() and fb.exists()):
            lines.append(f"| {row} | {half} | {s} -> {t} | - | - | no vit-features |")
            continue
        a = read_artifact(args.shapes / s / "intake.h5", "intake", fields=["vertices", "faces"])
        b = read_artifact(args.shapes / t / "intake.h5", "intake", fields=["vertices", "faces"])
        lm = args.pairs / s / t / "lift-matches.h5" if args.pairs else None
        matches = None
        if lm is not None and lm.exists():
            m = read_artifact(lm, "lift-matches", fields=["src_face", "tgt_face"])
            matches = (m["src_face"], m["tgt_face"])
        got = [cones_at(a, b, fa, fb, matches, v, cfg) for v in args.values]
        same = got[0][2] == got[1][2]
        if not same:
            changed.append(row)
        cell = [f"{sel} {', '.join(names)}".strip() for sel, names, _ in got]
        lines.append(f"| {row} | {half} | {s} -> {t} | {cell[0]} | {cell[1]} | {'same' if same else '**changed**'} |")
        print(lines[-1], flush=True)
    lines += ["", f"Rows whose cones change: {', '.join(map(str, changed)) or 'none'}."]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
