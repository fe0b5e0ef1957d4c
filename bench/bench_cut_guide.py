"""Does cutting B along the matched images of A's cut paths (cut_slim.guide_b: matches) help distill-map?

For pairs of a finished batch run with B's own shortest-path cut (``--config 'cut_slim={guide_b: none}'``;
the default is ``matches`` now, and a batch whose cut-slim-B artifacts were guided is refused), reruns cut-slim for B with ``guide_b: matches``, then overfit-fB (where distill-map uses
the neural surface) and distill-map on it, into a scratch folder, and scores both distill-map maps against
the ground truth. Each pair runs its three stages in one thread; ``--jobs`` pairs at a time.

    python bench/bench_cut_guide.py --results /tmp/r/results --dataset faust_r --rows 0-11 \
        --work /tmp/cut_guide --out bench/results/cut_guide_faust_r.md
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from benchlib import command_line, commit, dev_rows, publish

REPO = Path(__file__).resolve().parents[1]


def run_stage(script: str, args: list[str], flags: list[str], log: Path) -> bool:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}
    cmd = [sys.executable, str(REPO / "stages" / script), *args, *flags, "--threads", "1"]
    with open(log, "w") as f:
        return subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env, cwd=REPO).returncode == 0


def guided_pair(results: Path, work: Path, dataset: str, src: str, tgt: str, flags: dict, neural: bool) -> dict:
    pair = results / dataset / "pairs" / src / tgt
    out = work / f"{src}__{tgt}"
    out.mkdir(parents=True, exist_ok=True)
    shapes = results / dataset / "shapes"
    ok = run_stage("cut-slim.py", ["--side", "B", "--intake", str(shapes / tgt / "intake.h5"), "--cones",
                                   str(pair / "cone-selection.h5"), "--intake-a", str(shapes / src / "intake.h5"),
                                   "--matches", str(pair / "lift-matches.h5"), "--out", str(out / "cut-slim-B.h5")],
                   flags["cut_slim"], out / "cut-slim-B.log")
    surface = []
    if ok and neural:
        ok = run_stage("overfit.py", ["--side", "B", "--cut", str(out / "cut-slim-B.h5"), "--out",
                                      str(out / "overfit-fB.h5")], flags["overfit"], out / "overfit-fB.log")
        surface = ["--surface-b", str(out / "overfit-fB.h5")]
    if ok:
        ok = run_stage("distill-map.py", ["--cut-a", str(pair / "cut-slim-A.h5"), "--cut-b", str(out / "cut-slim-B.h5"),
                                          "--matches", str(pair / "lift-matches.h5"), *surface, "--out",
                                          str(out / "distill-map.h5")], flags["distill_map"], out / "distill-map.log")
    return {"ok": ok, "dir": out}


def score(results, dataset, root, src, tgt, distill_path):
    from nssm.artifact import read_artifact
    from nssm.evaluation import metrics
    from nssm.evaluation.evaluate import load_ground_truth
    from nssm.geometry.geodesics import GeodesicSolver

    shapes = results / dataset / "shapes"
    a, b = read_artifact(shapes / src / "intake.h5", "intake"), read_artifact(shapes / tgt / "intake.h5", "intake")
    truth = load_ground_truth(dataset, root, src, tgt, a, b)
    d = read_artifact(distill_path, "distill-map")
    solver = GeodesicSolver(b["vertices"], b["faces"], t_coef=metrics.T_COEF)
    acc = metrics.accuracy(b["vertices"], b["faces"], (d["map_ab_face"], d["map_ab_bary"]), truth.x, truth.y,
                           truth.y_sym, solver=solver)
    return {"acc": float(acc.acc), "acc_sym": float(acc.acc_sym) if truth.y_sym is not None else float("nan"),
            "loss": float(np.mean(d["loss_matches"][-100:])), "flips": int(d.attrs["n_flipped"]),
            "seconds": float(d.attrs["train_seconds"])}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--rows", required=True, help="0-based rows of the pair list: 0-11 or 0,1,46,47")
    parser.add_argument("--work", type=Path, required=True, help="scratch folder for the guided artifacts")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--load", default="2 cores, this benchmark alone (two 1-thread pairs at a time)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()

    from nssm.artifact import read_artifact
    from nssm.config import stage_params, to_flags

    cfg, entry, chosen = dev_rows(args.dataset, args.rows)
    root = entry["root"]
    params = {s: stage_params(cfg, s, args.dataset) for s in ("cut_slim", "overfit", "distill_map")}
    params["cut_slim"]["guide_b"] = "matches"
    flags = {s: shlex.split(to_flags(p)) for s, p in params.items()}
    neural = params["distill_map"]["surface"] == "neural"

    for _, _, s, t in chosen:
        cut_b = args.results / args.dataset / "pairs" / s / t / "cut-slim-B.h5"
        if read_artifact(cut_b, "cut-slim", fields=[]).attrs.get("guide", "shortest") == "matches":
            raise SystemExit(f"{cut_b}: already cut along the guide; run the batch with "
                             "--config 'cut_slim={guide_b: none}' to compare against B's own shortest paths")
    with ThreadPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(lambda c: guided_pair(args.results, args.work, args.dataset, c[2], c[3], flags, neural),
                             chosen))
    lines = [f"# B's cut along the matched images of A's (cut_slim.guide_b: matches): {args.dataset}, rows {args.rows}",
             "", f"`{command_line()}` at commit {commit()}; load: {args.load}.", "",
             "distill-map's map (before refine-map), direct Acc (sym), its final match loss (mean of the last 100 "
             "iterations, surface units) and flipped triangles, with B cut along its own shortest paths (the batch's "
             "artifacts) and along the guide. `guided cut` says what cut-slim did: `matches`, or the shortest-path "
             "cut where the guided one could not be laid out.", "",
             "| row | half | pair | shortest: Acc (sym) | loss | flips | guided: Acc (sym) | loss | flips | guided cut |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    plain_acc, guided_acc = {"tune": [], "report": []}, {"tune": [], "report": []}
    for (i, half, s, t), run in zip(chosen, runs):
        p = score(args.results, args.dataset, root, s, t, args.results / args.dataset / "pairs" / s / t / "distill-map.h5")
        plain_acc[half].append(p["acc"])
        row = f"| {i} | {half} | {s} -> {t} | {p['acc']:.3f} ({p['acc_sym']:.3f}) | {p['loss']:.3f} | {p['flips']} |"
        if run["ok"]:
            g = score(args.results, args.dataset, root, s, t, run["dir"] / "distill-map.h5")
            guided_acc[half].append(g["acc"])
            how = read_artifact(run["dir"] / "cut-slim-B.h5", "cut-slim", fields=[]).attrs["guide"]
            how = "matches" if how == "matches" else "shortest (guided layout failed)"
            row += f" {g['acc']:.3f} ({g['acc_sym']:.3f}) | {g['loss']:.3f} | {g['flips']} | {how} |"
        else:
            guided_acc[half].append(float("nan"))
            row += f" failed (see {run['dir']}) | | | |"
        lines.append(row)
    lines += ["", "| half | pairs | shortest: Acc mean | guided: Acc mean |", "|---|---|---|---|"]
    for half in ("tune", "report"):
        lines.append(f"| {half} | {len(plain_acc[half])} | {np.mean(plain_acc[half]):.3f} | {np.nanmean(guided_acc[half]):.3f} |")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
