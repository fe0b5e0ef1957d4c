"""Map quality on a dataset's dev list, ours with and without refinement beside the baselines, by half.

Runs the workflow on the chosen rows of the dataset's pair list (unless ``--no-run``), then prints and
records one table per half: the *tune* half (0-based even rows, where parameters were chosen) and the
*report* half (odd rows, never looked at while tuning), so a reader sees whether a number was tuned
on itself. Columns per method: mean and median Acc (direct), mean Acc_sym, left/right swaps
(Acc > 2 x Acc_sym), Bij, Inv (3D), and for ours the flipped triangles in the square and the pair
stages' seconds.

    python bench/bench_quality.py --dataset faust_r --rows 0-7 --results /tmp/q/results \
        --out bench/results/quality_faust_r.md

The rows are 0-based indices into the dataset's pair list; ``--rows 0-7`` or ``--rows 0,1,46,47``.
Timings are Snakemake's per-job benchmark TSVs: say what else ran on the machine (``--load``).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from benchlib import benchmark_file, command_line, commit, dev_rows, publish
from nssm.catalog import METHODS

REPO = Path(__file__).resolve().parents[1]

# our maps through the square (flips and the paper's 2D Inv apply; not nssm_zoomout's vertex map), each by the
# stage whose artifact counts its flips
SEAMLESS = {m.name: m.map_stage for m in METHODS if m.ours and m.vertex_fields is None}
# the pair stages' seconds column of each of our methods, by the stage that wrote its map
SECONDS_COLUMN = {m.name: {"refine-map": "seconds_refine", "distill-map": "seconds_distill"}[m.map_stage]
                  for m in METHODS if m.ours}
OUR_STAGES = ("align", "lift-matches", "cone-selection", "cut-slim-A", "cut-slim-B", "overfit-fB", "distill-map")


# SHREC'07 ships BIM's own per-landmark errors (not its maps): tabulated beside ours as a method of its own
STORED_BIM = "bim_stored"


def stored_bim_row(reader, src: str, tgt: str) -> dict:
    """The report's reader of BIM's stored result (nssm.report.collect.stored_readers): Acc from its Stats block,
    Acc_sym from StatsWithFlip (the better of the direct and the whole-map flipped ground truth)."""
    from nssm.errors import NssmError

    try:
        got = reader(src, tgt)
    except (NssmError, OSError) as exc:
        return {"error": str(exc).split(" -- ")[0]}
    return {"acc": got["acc"], "acc_sym": got["acc_flip"], "bij": math.nan, "inv": math.nan}


def same_pairs(rows, ours: str, other: str) -> str:
    """Both methods' mean and median Acc on the pairs where both have a result."""
    both = [r for r in rows if "error" not in r[ours] and "error" not in r[other]]
    if not both:
        return ""
    a, b = np.array([r[ours]["acc"] for r in both]), np.array([r[other]["acc"] for r in both])
    return (f"On the {len(both)} pairs where both have a result: {ours} {_f(a.mean())} mean / {_f(float(np.median(a)))} "
            f"median, {other} {_f(b.mean())} / {_f(float(np.median(b)))}; {ours} better on {int((a < b).sum())}.")


def pair_row(results: Path, dataset: str, src: str, tgt: str, methods, stored=None) -> dict:
    from nssm.artifact import read_artifact
    from nssm.errors import NssmError

    pair = results / dataset / "pairs" / src / tgt
    bench = results / dataset / "benchmarks" / "pairs" / src / tgt
    row = {"pair": f"{src} -> {tgt}"}
    for m in methods:
        if m == STORED_BIM:
            row[m] = stored_bim_row(stored["bim"], src, tgt)
            continue
        try:
            a = read_artifact(pair / f"evaluate-{m}.h5", "evaluate", fields=["errors"])
            row[m] = {k: float(a.attrs[k]) for k in ("acc", "acc_sym", "bij", "inv")}
        except NssmError as exc:
            row[m] = {"error": str(exc).split(" -- ")[0]}
    for m, stage in SEAMLESS.items():
        if m in row and "error" not in row[m]:
            try:
                row[m]["flips"] = int(read_artifact(pair / f"{stage}.h5", stage, fields=["map_ab_face"]).attrs["n_flipped"])
                n_faces = len(read_artifact(results / dataset / "shapes" / src / "intake.h5", "intake",
                                            fields=["faces"])["faces"])
                # the paper's Inv: the fraction of A's triangles that flip in the square
                row[m]["inv2d"] = row[m]["flips"] / n_faces
            except NssmError:
                row[m]["flips"] = row[m]["inv2d"] = math.nan
    distill = sum(benchmark_file(bench / f"{s}.tsv")[0] for s in OUR_STAGES)
    row["seconds_distill"] = distill
    row["seconds_refine"] = distill + benchmark_file(bench / "refine-map.tsv")[0]
    return row


def _f(x, digits=3) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def half_table(rows, methods) -> list[str]:
    lines = ["| method | pairs | Acc mean | Acc median | Acc_sym mean | swaps | Bij | Inv | Inv 2D | flips (max) | s/pair |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for m in methods:
        ok = [r[m] for r in rows if "error" not in r[m]]
        if not ok:
            lines.append(f"| {m} | 0/{len(rows)} | | | | | | | | | |")
            continue
        acc = np.array([v["acc"] for v in ok])
        sym = np.array([v["acc_sym"] for v in ok])
        swaps = int(np.sum(acc > 2 * sym)) if not np.isnan(sym).all() else "-"
        flips = [v.get("flips", math.nan) for v in ok]
        secs = SECONDS_COLUMN.get(m)
        s = _f(float(np.nanmean([r[secs] for r in rows if "error" not in r[m]])), 0) if secs else ""
        lines.append(
            f"| {m} | {len(ok)}/{len(rows)} | {_f(acc.mean())} | {_f(float(np.median(acc)))} | {_f(float(np.nanmean(sym)))} "
            f"| {swaps} | {_f(float(np.nanmean([v['bij'] for v in ok])))} | {_f(float(np.nanmean([v['inv'] for v in ok])))} "
            f"| {'-' if m not in SEAMLESS else _f(float(np.nanmean([v.get('inv2d', math.nan) for v in ok])), 4)} "
            f"| {'-' if m not in SEAMLESS else _f(float(np.nanmax(flips)), 0)} | {s} |")
    return lines


def per_pair_table(rows, methods) -> list[str]:
    lines = ["| row | half | pair | " + " | ".join(f"{m} Acc (sym)" for m in methods) + " |",
             "|---|---|---|" + "---|" * len(methods)]
    for r in rows:
        cells = ["failed" if "error" in r[m] else f"{_f(r[m]['acc'])} ({_f(r[m]['acc_sym'])})" for m in methods]
        lines.append(f"| {r['row']} | {r['half']} | {r['pair']} | " + " | ".join(cells) + " |")
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--rows", required=True, help="0-based rows of the pair list: 0-7 or 0,1,46,47")
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--methods", nargs="+", default=["nssm", "nssm_distill", "nssm_zoomout", "zoomout"])
    parser.add_argument("--no-run", action="store_true", help="only tabulate existing artifacts")
    parser.add_argument("--load", default="2 cores, this benchmark alone", help="what else ran (recorded)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()

    cfg, entry, chosen = dev_rows(args.dataset, args.rows)
    pairs_path = entry["pairs"]
    from nssm.report.collect import stored_readers

    stored = stored_readers(entry["adapter"], entry["root"], ["bim"])
    if "bim" in stored and STORED_BIM not in args.methods:
        args.methods.append(STORED_BIM)
    if not args.no_run:
        targets = [str(args.results / args.dataset / "pairs" / s / t / f"evaluate-{m}.h5")
                   for _, _, s, t in chosen for m in args.methods if m != STORED_BIM]
        subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "--keep-going", "--config",
                        f"run={args.dataset}", f"results={args.results}", "--", *targets], cwd=REPO, check=False)
    table = []
    for i, half, s, t in chosen:
        r = pair_row(args.results, args.dataset, s, t, args.methods, stored)
        r.update(row=i, half=half)
        table.append(r)
    lines = [f"# Map quality: {args.dataset}, rows {args.rows} of {pairs_path.name}", "",
             f"`{command_line()}` at commit {commit()}; load: {args.load}.", "",
             "Acc is direct (a left/right swap counts as an error); a swap is a pair with Acc > 2 x Acc_sym. "
             "Inv is the 3D test of evaluate; flips are mapped triangles of A with negative area in the square "
             "(ours only), Inv 2D their fraction of A's triangles (the paper's Inv). s/pair: our pair stages (align to distill-map, plus refine-map for nssm), shape stages "
             "excluded (cached per shape).", ""]
    for half in ("tune", "report"):
        rows_h = [r for r in table if r["half"] == half]
        if rows_h:
            lines += [f"## {half} half ({'parameters chosen here' if half == 'tune' else 'held out from tuning'})", ""]
            lines += half_table(rows_h, args.methods) + [""]
    lines += ["## all rows", ""] + half_table(table, args.methods) + [""]
    if STORED_BIM in args.methods:
        lines += [same_pairs(table, "nssm", STORED_BIM), ""]
    lines += ["## per pair", ""]
    lines += per_pair_table(table, args.methods)
    failures = [f"- row {r['row']} {r['pair']} ({m}): {r[m]['error']}" for r in table for m in args.methods if "error" in r[m]]
    if failures:
        lines += ["", "Failed:", *failures]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
