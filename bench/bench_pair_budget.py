"""Per-pair time and memory budget: the seconds and peak memory of every stage that makes one pair's
final map (intake to refine-map; no evaluation), from a fresh results folder.

    python bench/bench_pair_budget.py --dataset faust_r --row 0 --dataset shrec07 --row 6 \
        --results /tmp/budget --load "2 idle cores" --out bench/results/pair_budget.md

Each ``--dataset``/``--row`` pair adds one pair (0-based row of the dataset's pair list). The pair runs
alone with ``snakemake --cores 2`` (the two shapes' stages in parallel, as in a batch); the table
gives each job's seconds and peak RSS from Snakemake's ``benchmark:`` files, the wall time of the
whole run, and the targets of issue 13 (intake to distill-map <= 2 min, with refine-map <= 3 min,
peak RSS <= 2 GB per job). Say what else ran on the machine (``--load``).
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

from benchlib import benchmark_file, command_line, publish

REPO = Path(__file__).resolve().parents[1]

SHAPE_STEPS = ("intake", "render-views", "vit-features")
PAIR_STEPS = ("align", "lift-matches", "cone-selection", "cut-slim-A", "cut-slim-B", "overfit-fA", "overfit-fB",
              "distill-map", "refine-map")
TARGET_DISTILL_S, TARGET_REFINE_S, TARGET_RSS_MB = 120.0, 180.0, 2048.0


def run_pair(dataset: str, row: int, results: Path, configfile: Path | None = None) -> dict:
    import yaml

    from nssm.config import validate_config
    from nssm.data.datasets import read_pairs

    cfg = validate_config(yaml.safe_load((REPO / "config.yaml").read_text()))
    pairs_path = Path(cfg["datasets"][dataset]["pairs"])
    pairs_path = pairs_path if pairs_path.is_absolute() else REPO / pairs_path
    src, tgt = read_pairs(pairs_path, 0)[row]
    out = results / dataset
    if out.exists():
        shutil.rmtree(out)  # a fresh folder: every stage of the pair runs, the shapes' too
    target = out / "pairs" / src / tgt / "refine-map.h5"
    t0 = time.perf_counter()
    extra = ["--configfile", str(configfile)] if configfile else []
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", *extra, "--config", f"run={dataset}",
                           f"results={results}", "--", str(target)], cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
    bench = out / "benchmarks"
    steps = []
    for step in SHAPE_STEPS:
        for shape in dict.fromkeys((src, tgt)):
            steps.append((f"{step} ({shape})", "shape", *benchmark_file(bench / "shapes" / shape / f"{step}.tsv")))
    for step in PAIR_STEPS:
        steps.append((step, "pair", *benchmark_file(bench / "pairs" / src / tgt / f"{step}.tsv")))
    faces = []
    from nssm.artifact import read_artifact

    for shape in (src, tgt):
        try:
            faces.append(len(read_artifact(out / "shapes" / shape / "intake.h5", "intake", fields=["faces"])["faces"]))
        except Exception:  # noqa: BLE001 - a failed intake leaves no artifact: the table says so
            faces.append(0)
    return {"dataset": dataset, "row": row, "pair": f"{src} -> {tgt}", "faces": faces, "steps": steps, "wall": wall,
            "ok": proc.returncode == 0}


def _f(x, digits=1) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def table(r: dict) -> list[str]:
    ran = [s for s in r["steps"] if not math.isnan(s[2])]
    before_refine = sum(s[2] for s in ran if s[0] != "refine-map")
    total = sum(s[2] for s in ran)
    peak = max((s[3] for s in ran), default=math.nan)
    lines = [f"## {r['dataset']} row {r['row']}: {r['pair']} ({r['faces'][0]} and {r['faces'][1]} faces)"
             + ("" if r["ok"] else " -- the run FAILED, see stderr"), "",
             "| stage | per | seconds | peak RSS (MB) |", "|---|---|---|---|"]
    lines += [f"| {name} | {per} | {_f(s)} | {_f(m, 0)} |" for name, per, s, m in ran]
    lines += ["", f"- sum of the stages' seconds, intake to distill-map: **{before_refine:.0f} s** "
              f"(target <= {TARGET_DISTILL_S:.0f} s); with refine-map: **{total:.0f} s** (target <= {TARGET_REFINE_S:.0f} s)",
              f"- wall time of the run with `--cores 2` (the two shapes in parallel, Snakemake's start included): "
              f"**{r['wall']:.0f} s**",
              f"- largest peak RSS of a job: **{peak:.0f} MB** (target <= {TARGET_RSS_MB:.0f} MB)", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", action="append", required=True)
    ap.add_argument("--row", action="append", type=int, required=True)
    ap.add_argument("--results", type=Path, required=True, help="a scratch folder (each dataset's part is replaced)")
    ap.add_argument("--load", required=True, help="what else ran on the machine")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--configfile", type=Path, default=None,
                    help="settings merged over config.yaml (Snakemake's --configfile), recorded in the table")
    args = ap.parse_args()
    if len(args.dataset) != len(args.row):
        ap.error("give one --row per --dataset")
    args.results = args.results.resolve()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    lines = ["# Per-pair time and memory budget", "", f"`{command_line()}` at commit {commit}; load: {args.load}.", "",
             "Seconds and peak RSS per job from Snakemake's benchmark files, the pair computed alone from a fresh "
             "results folder (its shapes' stages included), "
             + (f"config.yaml with `{args.configfile.name}` merged over it: `{args.configfile.read_text().strip()}`."
                if args.configfile else "default configuration."), ""]
    for dataset, row in zip(args.dataset, args.row):
        lines += table(run_pair(dataset, row, args.results, args.configfile and args.configfile.resolve()))
    publish(lines, args.out)


if __name__ == "__main__":
    main()
