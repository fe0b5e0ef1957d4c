"""refine-map rerun on finished pairs with some of its settings changed, scored against the stored run.

Choosing a refine-map setting needs its effect on the final map, and a batch from scratch spends most of its
time before refine-map. This reruns only refine-map and evaluate (method ``nssm``) on finished pair folders:
each pair's stored ``refine-map.h5`` records the command that made it (``argv_json``); that command is run again
with ``--out`` redirected into ``--work`` and the setting's flags appended (the last flag wins), then the stored
``evaluate-nssm.h5``'s command on the new map. The table puts each setting's Acc beside the stored one, pair by
pair, with the means, Bij, flipped triangles and the training loop's seconds.

    python bench/bench_refine_knobs.py --work /tmp/knobs \
        --pairs /tmp/res/faust_r/pairs/tr_reg_010/tr_reg_012 /tmp/res/faust_r/pairs/tr_reg_011/tr_reg_013 \
        --setting 'n_matches 2048=--n-matches 2048' --setting 'lr 3e-3, 2000 it=--lr 0.003 --iterations 2000' \
        --dataset-root /work/shared/data/faust_r --load "2 cores, two 1-thread jobs at a time" \
        --out bench/results/refine_knobs_faust_r.md

The stage scripts of this checkout run (``stages/``); the stored run may come from another commit, so say in
``--load`` (or check that) refine-map's code did not change in between. Runs already in ``--work`` are reused.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from benchlib import REPO, command_line, commit, publish


def parse_setting(text: str) -> tuple[str, list[str]]:
    name, sep, flags = text.partition("=")
    if not sep or not name.strip():
        raise SystemExit(f"--setting {text!r}: write it as 'NAME=--flag value ...'")
    return name.strip(), shlex.split(flags)


def stored(pair: Path, stage: str, name: str):
    from nssm.artifact import read_artifact

    path = pair / name
    if not path.exists():
        raise SystemExit(f"{path}: missing; --pairs takes finished pair folders (refine-map and evaluate-nssm run)")
    return read_artifact(path, stage, fields=[])


def rerun(pair: Path, flags: list[str], work: Path, dataset_root: str | None) -> dict:
    """Run refine-map with ``flags`` and evaluate on ``pair`` into ``work`` (reused where done); its numbers."""
    from nssm.artifact import read_artifact

    work.mkdir(parents=True, exist_ok=True)
    refined, scored = work / "refine-map.h5", work / "evaluate-nssm.h5"
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE", OMP_NUM_THREADS="1")
    if not refined.exists():
        argv = json.loads(stored(pair, "refine-map", "refine-map.h5").attrs["argv_json"])
        argv[argv.index("--out") + 1] = str(refined)
        with open(work / "refine-map.log", "w") as log:
            subprocess.run([sys.executable, str(REPO / "stages" / "refine-map.py"), *argv[1:], *flags], check=True,
                           env=env, stdout=log, stderr=subprocess.STDOUT)
    if not scored.exists():
        argv = json.loads(stored(pair, "evaluate", "evaluate-nssm.h5").attrs["argv_json"])
        argv[argv.index("--map") + 1] = str(refined)
        argv[argv.index("--out") + 1] = str(scored)
        if dataset_root:
            argv[argv.index("--dataset-root") + 1] = dataset_root
        with open(work / "evaluate.log", "w") as log:
            subprocess.run([sys.executable, str(REPO / "stages" / "evaluate.py"), *argv[1:]], check=True, env=env,
                           stdout=log, stderr=subprocess.STDOUT)
    return numbers(read_artifact(refined, "refine-map", fields=[]), read_artifact(scored, "evaluate", fields=[]))


def numbers(refine, evaluate) -> dict:
    return {"acc": float(evaluate.attrs["acc"]), "bij": float(evaluate.attrs["bij"]),
            "flips": int(refine.attrs["n_flipped"]), "seconds": float(refine.attrs["train_seconds"]),
            "check": str(refine.attrs["final_check"])}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=Path, nargs="+", required=True, help="finished pair folders")
    ap.add_argument("--setting", action="append", required=True, help="'NAME=--flag value ...' (repeatable)")
    ap.add_argument("--work", type=Path, required=True, help="where the reruns go (one folder per setting and pair)")
    ap.add_argument("--dataset-root", help="the dataset's folder, where the stored evaluate command's is gone")
    ap.add_argument("--jobs", type=int, default=2, help="reruns at a time (each one torch thread)")
    ap.add_argument("--load", default="not stated")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    settings = [parse_setting(s) for s in args.setting]
    base = {p: numbers(stored(p, "refine-map", "refine-map.h5"), stored(p, "evaluate", "evaluate-nssm.h5"))
            for p in args.pairs}
    tasks = [(name, p, flags) for name, flags in settings for p in args.pairs]

    def one(task):
        name, p, flags = task
        folder = args.work / re.sub(r"[^A-Za-z0-9.-]+", "_", name) / f"{p.parent.name}_{p.name}"
        result = rerun(p, flags, folder, args.dataset_root)
        print(f"{name}: {p.parent.name} -> {p.name}: Acc {result['acc']:.4f} (stored {base[p]['acc']:.4f})", flush=True)
        return task[:2], result

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        runs = dict(pool.map(one, tasks))
    names = ["stored"] + [n for n, _ in settings]
    got = {("stored", p): base[p] for p in args.pairs} | runs
    lines = [f"# refine-map settings rerun on {len(args.pairs)} finished pairs", "",
             f"`{command_line()}` at commit {commit()}; load: {args.load}.", "",
             "Settings (flags appended to each pair's stored refine-map command):", ""]
    lines += [f"- **{n}**: `{' '.join(f) or '(none)'}`" for n, f in settings] + [""]
    lines += ["Acc direct, per pair:", "", "| pair | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for p in args.pairs:
        lines.append(f"| {p.parent.name} -> {p.name} | " + " | ".join(f"{got[n, p]['acc']:.4f}" for n in names) + " |")
    lines += ["", "| setting | Acc mean | Bij mean | flips (max) | train s (mean) | final check rejected |",
              "|---|---|---|---|---|---|"]
    for n in names:
        rs = [got[n, p] for p in args.pairs]
        k = len(rs)
        lines.append(f"| {n} | {sum(r['acc'] for r in rs) / k:.4f} | {sum(r['bij'] for r in rs) / k:.4f} | "
                     f"{max(r['flips'] for r in rs)} | {sum(r['seconds'] for r in rs) / k:.0f} | "
                     f"{sum(r['check'].startswith('rejected') for r in rs)} |")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
