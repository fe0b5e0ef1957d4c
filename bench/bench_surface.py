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
import sys
import time
from pathlib import Path


import numpy as np

from nssm.cli import Context
from nssm.config import section_defaults
from nssm.data.datasets import read_pairs
from nssm.stages import distill_map, evaluate, overfit

REPO = Path(__file__).resolve().parents[1]

from benchlib import command_line, publish
ROOTS = {"faust_r": REPO.parent / "shared" / "data" / "faust_r", "toy": REPO / "data" / "toy"}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, required=True)
    ap.add_argument("--dataset", default="faust_r")
    ap.add_argument("--pairs", type=int, default=4, help="first N pairs of the dataset's pair list that have layouts")
    ap.add_argument("--start", type=int, default=0, help="skip this many of those pairs first")
    ap.add_argument("--work", type=Path, default=Path("/tmp/nssm_bench_surface"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--also-smoothness", nargs="*", default=[], choices=["h", "surface_map"],
                    help="extra neural runs with distill_map.neural_smoothness set to these")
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
             and (res / "pairs" / p[0] / p[1] / "lift-matches.h5").exists()][args.start : args.start + args.pairs]
    rows = []
    for src, tgt in pairs:
        pdir, wdir = res / "pairs" / src / tgt, args.work / src / tgt
        wdir.mkdir(parents=True, exist_ok=True)
        ia, ib = res / "shapes" / src / "intake.h5", res / "shapes" / tgt / "intake.h5"
        row = {"pair": f"{src} -> {tgt}"}
        fid = {}
        for side in ("A", "B"):
            t = time.perf_counter()
            fid[side] = overfit.run({"cut": pdir / f"cut-slim-{side}.h5"}, wdir / f"overfit-f{side}.h5", params["overfit"],
                                    Context(threads=args.threads, options={"side": side}))
            row[f"overfit_{side}_s"] = time.perf_counter() - t
            row[f"fid_{side}"] = fid[side]
        for surface in ("pl", "neural") + tuple(f"neural-{v}" for v in args.also_smoothness):
            dp = {**params["distill_map"], "surface": surface.split("-")[0]}
            if "-" in surface:
                dp["neural_smoothness"] = surface.split("-")[1]
            out = wdir / f"distill-{surface}.h5"
            t = time.perf_counter()
            inputs = {"cut_a": pdir / "cut-slim-A.h5", "cut_b": pdir / "cut-slim-B.h5", "matches": pdir / "lift-matches.h5",
                      "surface_a": wdir / "overfit-fA.h5", "surface_b": wdir / "overfit-fB.h5"}
            stats = distill_map.run(inputs, out, dp, Context(threads=args.threads))
            row[f"distill_{surface}_s"] = time.perf_counter() - t
            ev = evaluate.run({"intake_a": ia, "intake_b": ib, "map": out}, wdir / f"eval-{surface}.h5", params["evaluate"],
                              Context(options={"map_stage": "distill-map", "adapter": args.dataset, "dataset_root": root,
                                               "src": src, "tgt": tgt, "method": None}))
            row[surface] = {k: ev[k] for k in ("acc", "acc_sym", "bij", "inv")} | {"flipped": stats["n_flipped"]}
        rows.append(row)
        print(json.dumps(row, default=float), file=sys.stderr, flush=True)

    variants = ["pl", "neural"] + [f"neural-{v}" for v in args.also_smoothness]
    lines = ["# distill_map.surface: pl vs neural", "", "```", command_line(),
             "```", "", f"overfit parameters: `{json.dumps(params['overfit'])}`; distill parameters: "
             f"`{json.dumps(params['distill_map'])}`; {args.threads} threads. `neural` uses the configured "
             "neural_smoothness, `neural-X` sets it to X. Fidelity in units of sqrt(area) (f_A / f_B).", "",
             "| pair | overfit A / B s | pos mean | pos max | normal median deg | seam mean | "
             + " | ".join(f"{v} s | {v} Acc | {v} Acc_sym | {v} Inv" for v in variants) + " |",
             "|---|---|---|---|---|---|" + "---|" * (4 * len(variants))]
    for r in rows:
        fa, fb = r["fid_A"], r["fid_B"]
        cells = [f"{r['overfit_A_s']:.0f} / {r['overfit_B_s']:.0f}",
                 f"{fa['position_mean']:.4f} / {fb['position_mean']:.4f}",
                 f"{fa['position_max']:.3f} / {fb['position_max']:.3f}",
                 f"{fa['normal_median_deg']:.0f} / {fb['normal_median_deg']:.0f}",
                 f"{fa['seam_mean']:.4f} / {fb['seam_mean']:.4f}"]
        for v in variants:
            cells += [f"{r[f'distill_{v}_s']:.0f}", f"{r[v]['acc']:.4f}", f"{r[v]['acc_sym']:.4f}", f"{r[v]['inv']:.4f}"]
        lines.append(f"| {r['pair']} | " + " | ".join(cells) + " |")
    if rows:
        ovf = np.mean([r["overfit_A_s"] + r["overfit_B_s"] for r in rows])
        means = ", ".join(f"{v} Acc {np.mean([r[v]['acc'] for r in rows]):.4f} in "
                          f"{np.mean([r[f'distill_{v}_s'] for r in rows]) + (ovf if v != 'pl' else 0):.0f} s"
                          for v in variants)
        lines += ["", f"Mean over {len(rows)} pairs (neural seconds include both overfits, {ovf:.0f} s): {means}."]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
