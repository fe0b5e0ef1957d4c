"""Benchmark cone selection + cut + SLIM on FAUST dev pairs and on ~40-50k-face meshes.

Fuzzy matches are synthetic: the ground-truth rows (``corres/*.vts``, 1-based) repeated over 3
"views", each vertex turned into one of its faces, plus 30 % uniformly random noise matches.
The large cases are a FAUST pair subdivided once (midpoint; original vertex ids are kept, so
the ground truth still applies; 40k faces) and SHREC'07 armadillo 281 (50.5k faces, cones by
farthest-point sampling, cut+SLIM only).

Usage: python bench/bench_cut_slim.py [--pairs 4] [--skip-large]
Targets (2 cores): <= 20 s per 5k-vertex pair, <= 90 s per 50k-face shape.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing
from nssm.cones import select_cones  # noqa: E402
from nssm.cut import cut_to_square  # noqa: E402
from nssm.meshio import read_mesh  # noqa: E402
from nssm.param import parameterise  # noqa: E402

DATA = Path("/work/shared/data")
FAUST = DATA / "faust_r" / "vtx_5k"


def load(path):
    V, F = read_mesh(path)
    V = V - V.min(axis=0)
    return V / V.max(axis=0).max(), F  # as intake normalises: longest bbox side 1


def synthetic_matches(VA, FA, VB, FB, gt_a, gt_b, views=3, noise=0.3, seed=0):
    def face_of(F, n):
        face = np.full(n, -1, dtype=np.int64)
        for k in range(3):
            face[F[:, k]] = np.arange(len(F))
        return face

    rng = np.random.default_rng(seed)
    src = np.tile(face_of(FA, len(VA))[gt_a], views)
    tgt = np.tile(face_of(FB, len(VB))[gt_b], views)
    k = int(noise * len(src))
    return (
        np.concatenate([src, rng.integers(0, len(FA), k)]),
        np.concatenate([tgt, rng.integers(0, len(FB), k)]),
    )


def gt(name):
    return np.loadtxt(FAUST / "corres" / f"{name}.vts", dtype=np.int64) - 1


def shape_row(label, V, F, cones, centre):
    t0 = time.perf_counter()
    cut = cut_to_square(V, F, cones, centre)
    t_cut = time.perf_counter() - t0
    res = parameterise(cut)
    t_param = time.perf_counter() - t0 - t_cut
    r = res.report
    return {
        "case": label,
        "faces": len(F),
        "cut_s": t_cut,
        "param_s": t_param,
        "iters": r.slim_iterations,
        "flips": r.n_flipped,
        "fallback": r.fallback,
        "sym_dir": r.symmetric_dirichlet,
        "area_p50": r.area_distortion["p50"],
        "area_p90": r.area_distortion["p90"],
        "conf_p50": r.conformal_distortion["p50"],
        "conf_p90": r.conformal_distortion["p90"],
        "twin_err": r.twin_max_error,
    }


def run_pair(label, VA, FA, VB, FB, gt_a, gt_b):
    src, tgt = synthetic_matches(VA, FA, VB, FB, gt_a, gt_b)
    t0 = time.perf_counter()
    cones = select_cones(VA, FA, VB, FB, src, tgt)
    t_cones = time.perf_counter() - t0
    rows = [
        shape_row(f"{label} A", VA, FA, cones.vertices_a, cones.centre),
        shape_row(f"{label} B", VB, FB, cones.vertices_b, cones.centre),
    ]
    total = t_cones + sum(r["cut_s"] + r["param_s"] for r in rows)
    for r in rows:
        r["cones_s"] = t_cones
        r["pair_total_s"] = total
    return rows


def farthest_cones(V, F, k=3):
    import potpourri3d as pp

    solver = pp.MeshHeatMethodDistanceSolver(V, F)
    chosen = [int(np.argmax(solver.compute_distance(0)))]
    d = solver.compute_distance(chosen[0])
    while len(chosen) < k:
        chosen.append(int(np.argmax(d)))
        d = np.minimum(d, solver.compute_distance(chosen[-1]))
    return np.array(chosen)


def print_table(rows):
    cols = ["case", "faces", "cones_s", "cut_s", "param_s", "pair_total_s", "iters", "flips", "fallback",
            "sym_dir", "area_p50", "area_p90", "conf_p50", "conf_p90", "twin_err"]  # fmt: skip
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        print("| " + " | ".join(cells) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=4, help="number of FAUST dev pairs (pairs.txt order)")
    ap.add_argument("--skip-large", action="store_true", help="skip the 40k/50k-face cases")
    args = ap.parse_args()

    rows = []
    pairs = [line.split() for line in (DATA / "faust_r" / "pairs.txt").read_text().splitlines() if line.strip()]
    for a, b in pairs[: args.pairs]:
        VA, FA = load(FAUST / f"{a}.off")
        VB, FB = load(FAUST / f"{b}.off")
        rows += run_pair(f"{a}-{b}", VA, FA, VB, FB, gt(a), gt(b))
        print(f"done {a}-{b}: {rows[-1]['pair_total_s']:.1f} s", flush=True)
    if not args.skip_large:
        import trimesh

        a, b = "tr_reg_000", "tr_reg_001"
        VA, FA = trimesh.remesh.subdivide(*load(FAUST / f"{a}.off"))
        VB, FB = trimesh.remesh.subdivide(*load(FAUST / f"{b}.off"))
        rows += run_pair(f"{a}-{b} x4", VA, np.asarray(FA, np.int64), VB, np.asarray(FB, np.int64), gt(a), gt(b))
        print(f"done subdivided pair: {rows[-1]['pair_total_s']:.1f} s", flush=True)
        path = DATA / "shrec07" / "Meshes" / "281.off"
        if path.exists():
            V, F = load(path)
            t0 = time.perf_counter()
            cones = farthest_cones(V, F)
            row = shape_row("shrec07/281 (FPS cones)", V, F, cones, 0)
            row["cones_s"] = time.perf_counter() - t0 - row["cut_s"] - row["param_s"]
            rows.append(row)
    print_table(rows)


if __name__ == "__main__":
    main()
