"""The toy pair mapped with and without ``intake.decimate_to``: the exported map against the toy's dense ground
truth, in the input files' numbering, and the stages' seconds.

    python bench/bench_decimation.py --faces 0 3000 --results /tmp/dec --load "2 idle cores" \
        --out bench/results/decimation_toy.md

For each ``--faces`` value (0: no decimation) the dataset ``mine`` (the toy meshes, no ground truth read by the
workflow) runs ``snakemake --cores 2 maps`` into its own results folder with ``intake.decimate_to`` set, and
the export's A -> B points (``map.npz``, on creature_B.off itself) are compared with the dense ground truth
``data/toy/creature_A_to_creature_B.gt.txt``: the mean 3D distance over A's input vertices / sqrt(area of B).
Say what else ran on the machine (``--load``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

from benchlib import benchmark_file, command_line, commit, publish

REPO = Path(__file__).resolve().parents[1]
PAIR = REPO / "data" / "toy"


def _seconds(results: Path) -> float:
    """Sum of the jobs' seconds from Snakemake's benchmark files."""
    return sum(benchmark_file(tsv)[0] for tsv in results.rglob("*.tsv"))


def run(faces: int, results: Path) -> dict:
    sys.path.insert(0, str(REPO))
    from nssm.data.groundtruth import toy_dense_gt
    from nssm.data.meshio import read_mesh
    from nssm.geometry.topology import surface_area

    configfile = results / "decimate.yaml"
    results.mkdir(parents=True, exist_ok=True)
    configfile.write_text(f"datasets:\n  mine:\n    adapter: files\n    root: data/toy\n    pairs: data/toy/files_pairs.txt\n"
                          f"    overrides:\n      intake: {{decimate_to: {faces}}}\n")
    subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "maps", "--configfile", str(configfile),
                    "--config", "run=mine", f"results={results}"], cwd=REPO, check=True)
    VA, _ = read_mesh(PAIR / "creature_A.off")
    VB, FB = read_mesh(PAIR / "creature_B.off")
    export = np.load(results / "mine" / "pairs" / "creature_A" / "creature_B" / "export" / "map.npz")
    face, bary = export["a_to_b_face"], export["a_to_b_bary"]
    gt_face, gt_bary = toy_dense_gt(PAIR / "creature_A_to_creature_B.gt.txt", n_vertices=len(VA), n_faces=len(FB))
    ours = np.einsum("rj,rjd->rd", bary, VB[FB[face]])
    truth = np.einsum("rj,rjd->rd", gt_bary, VB[FB[gt_face]])
    readme = (results / "mine" / "pairs" / "creature_A" / "creature_B" / "export" / "README.txt").read_text()
    return {"faces": faces, "rows": len(face), "missing": int((face < 0).sum()),
            "error": float(np.linalg.norm(ours - truth, axis=1).mean() / np.sqrt(surface_area(VB, FB))),
            "seconds": _seconds(results / "mine" / "benchmarks"),
            "projected": "projected onto the input file's surface" in readme}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, nargs="+", default=[0, 3000])
    ap.add_argument("--results", type=Path, required=True)
    ap.add_argument("--load", default="not stated")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    rows = [run(n, args.results / f"faces_{n}") for n in args.faces]
    lines = ["# The toy pair with and without intake.decimate_to", "",
             f"`{command_line()}` at commit {commit()}; load: {args.load}.", "",
             "creature_A.off has 2506 vertices / 5008 faces, creature_B.off 3018 / 6032. Error: mean 3D distance of "
             "the exported A -> B points (on creature_B.off, input numbering) from the dense ground truth's, / "
             "sqrt(area of B). Seconds: sum of the jobs' (intake to export-map).", "",
             "| decimate_to | exported rows (of A's vertices) | rows without an image | images projected | "
             "error | seconds |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['faces'] or 'off'} | {r['rows']} | {r['missing']} | {'yes' if r['projected'] else 'no'} "
                     f"| {r['error']:.4f} | {r['seconds']:.0f} |")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
