#!/usr/bin/env python
"""Benchmark of ``distill_map.surface``: ``pl`` (B's exact piecewise-linear layout) against ``neural``
(overfit-fA / overfit-fB, then distill-map against f_B), on pairs whose cut-slim and lift-matches
artifacts exist in a results folder (e.g. after ``snakemake --cores 2 layouts --config run=faust_r``).

Per pair: overfit seconds and fidelity of both sides, distill seconds for each surface, and the
evaluate stage's Acc / Acc_sym / Bij / Inv of each final map. Every stage runs through its library
entry point with the config defaults (plus ``--set section.key=value`` overrides), into ``--work``.
Prints a markdown table and writes it (with the command line) to ``--out``.

    python bench/bench_surface.py --results /tmp/fb/results --dataset faust_r --pairs 4
"""

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from nssm.artifact import read_artifact  # noqa: E402
from nssm.config import section_defaults  # noqa: E402
from nssm.datasets import read_pairs  # noqa: E402
from nssm.evaluation import run_evaluate  # noqa: E402
from nssm.stage_distill import run_distill_map  # noqa: E402
from nssm.stage_overfit import run_overfit  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
ROOTS = {"faust_r": REPO.parent / "shared" / "data" / "faust_r", "toy": REPO / "data" / "toy"}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, required=True)
    ap.add_argument("--dataset", default="faust_r")
    ap.add_argument("--pairs", type=int, default=4, help="first N pairs of the dataset's pair list that have layouts")
    ap.add_argument("--work", type=Path, default=Path("/tmp/nssm_bench_surface"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE", help="parameter overrides")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "surface.md")
    args = ap.parse_args()
    params = {s: section_defaults(s) for s in ("overfit", "distill_map", "evaluate")}
    for item in args.set:
        key, value = item.split("=", 1)
        section, name = key.split(".")
        params[section][name] = json.loads(value)
    root = ROOTS[args.dataset]
    pair_list = root / ("pairs.txt")
    res = args.results / args.dataset
    pairs = [p for p in read_pairs(pair_list, 0) if (res / "pairs" / p[0] / p[1] / "cut-slim-B.h5").exists()
             and (res / "pairs" / p[0] / p[1] / "lift-matches.h5").exists()][: args.pairs]
    rows = []
    for src, tgt in pairs:
        pdir, wdir = res / "pairs" / src / tgt, args.work / src / tgt
        wdir.mkdir(parents=True, exist_ok=True)
        ia, ib = res / "shapes" / src / "intake.h5", res / "shapes" / tgt / "intake.h5"
        row = {"pair": f"{src} -> {tgt}"}
        fid = {}
        for side in ("A", "B"):
            t = time.perf_counter()
            fid[side] = run_overfit(pdir / f"cut-slim-{side}.h5", wdir / f"overfit-f{side}.h5", side, params["overfit"],
                                    args.threads)
            row[f"overfit_{side}_s"] = time.perf_counter() - t
            row[f"fid_{side}"] = fid[side]
        for surface in ("pl", "neural"):
            dp = {**params["distill_map"], "surface": surface}
            out = wdir / f"distill-{surface}.h5"
            t = time.perf_counter()
            stats = run_distill_map(pdir / "cut-slim-A.h5", pdir / "cut-slim-B.h5", pdir / "lift-matches.h5", out, dp,
                                    args.threads, "", wdir / "overfit-fA.h5", wdir / "overfit-fB.h5")
            row[f"distill_{surface}_s"] = time.perf_counter() - t
            ev = run_evaluate(ia, ib, out, "distill-map", args.dataset, root, src, tgt, wdir / f"eval-{surface}.h5",
                              params["evaluate"])
            row[surface] = {k: ev[k] for k in ("acc", "acc_sym", "bij", "inv")} | {"flipped": stats["n_flipped"]}
        rows.append(row)
        print(json.dumps(row, default=float), file=sys.stderr, flush=True)

    lines = ["# distill_map.surface: pl vs neural", "", "```", "python " + " ".join(shlex.quote(a) for a in sys.argv),
             "```", "", f"overfit parameters: `{json.dumps(params['overfit'])}`; distill iterations "
             f"{params['distill_map']['iterations']}; {args.threads} threads. Fidelity in units of sqrt(area).", "",
             "| pair | overfit A s | overfit B s | f_B pos mean / max | f_B normal deg | f_B seam | distill pl s | "
             "distill neural s | Acc pl | Acc neural | Acc_sym pl | Acc_sym neural | Inv pl | Inv neural |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fb = r["fid_B"]
        lines.append(
            f"| {r['pair']} | {r['overfit_A_s']:.0f} | {r['overfit_B_s']:.0f} | {fb['position_mean']:.4f} / "
            f"{fb['position_max']:.3f} | {fb['normal_mean_deg']:.1f} | {fb['seam_mean']:.4f} | {r['distill_pl_s']:.0f} | "
            f"{r['distill_neural_s']:.0f} | {r['pl']['acc']:.4f} | {r['neural']['acc']:.4f} | {r['pl']['acc_sym']:.4f} | "
            f"{r['neural']['acc_sym']:.4f} | {r['pl']['inv']:.4f} | {r['neural']['inv']:.4f} |")
    if rows:
        mean = {k: np.mean([r[s]["acc"] for r in rows]) for k, s in (("pl", "pl"), ("neural", "neural"))}
        secs = {s: np.mean([r[f"distill_{s}_s"] for r in rows]) for s in ("pl", "neural")}
        ovf = np.mean([r["overfit_A_s"] + r["overfit_B_s"] for r in rows])
        lines += ["", f"Mean over {len(rows)} pairs: Acc pl {mean['pl']:.4f}, neural {mean['neural']:.4f}; "
                  f"seconds per pair pl {secs['pl']:.0f}, neural {secs['neural'] + ovf:.0f} "
                  f"(overfit both sides {ovf:.0f} + distill {secs['neural']:.0f})."]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
