"""What evaluate's Bij costs on a large mesh, and how far its random vertex subset is from the whole mean.

Bij is a mean over the source's vertices of the geodesic distance between a vertex and its round trip
A -> B -> A; each vertex whose image leaves its one-ring costs one heat-method solve, so a 52k-vertex
SHREC'19 scan (25, 31, 32) took most of an evaluate job's time. ``evaluate.bij_max_vertices`` (default
6000) measures it on a seeded uniform subset instead. This times both on a shape mapped to itself by a
map with a known, varying round-trip error (forward: every vertex moved by a smooth random field of about
``--shift`` sqrt(area) and projected back to the surface; backward: the identity), and prints the whole
mean beside the subset's. On meshes where the whole is too slow (``--whole-max-vertices``) the whole
mean's time is estimated from the measured time per solve.

    python bench/bench_evaluate_bij.py --dataset shrec19 --shape 29 --shape 25 --load "2 idle cores" \\
        --out bench/results/evaluate_bij.md

Run it with nothing else on the machine (say what ran in ``--load``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from benchlib import command_line, commit, publish

REPO = Path(__file__).resolve().parents[1]


def shifted_map(V, F, shift, seed=0):
    """A self-map whose displacement varies smoothly over the surface: V moved by a random field made
    of a few low-frequency sines of the coordinates, scaled to a mean of ``shift`` sqrt(area)."""
    from nssm.evaluation.metrics import project_to_surface
    from nssm.geometry.triangles import face_areas

    rng = np.random.default_rng(seed)
    scale = np.sqrt(face_areas(V, F).sum())
    extent = np.ptp(V, axis=0).max()
    field = np.zeros_like(V)
    for _ in range(4):
        k = rng.normal(size=3) * 3.0 / extent
        field += np.sin(V @ k + rng.uniform(0, 2 * np.pi))[:, None] * rng.normal(size=3)[None, :]
    field *= shift * scale / np.linalg.norm(field, axis=1).mean()
    return project_to_surface(V, F, V + field)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", default="shrec19", help="a dataset of config.yaml (its mesh files are read)")
    ap.add_argument("--shape", action="append", required=True, help="shape id (repeat)")
    ap.add_argument("--shift", type=float, default=0.01, help="mean displacement of the test map, / sqrt(area)")
    ap.add_argument("--whole-max-vertices", type=int, default=20000,
                    help="above this, the whole mean is not computed; its time is estimated")
    ap.add_argument("--load", default="not stated")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    import yaml

    from nssm.config import section_defaults
    from nssm.data.datasets import adapter
    from nssm.data.meshio import read_mesh
    from nssm.evaluation import metrics as M
    from nssm.geometry.geodesics import GeodesicSolver

    entry = yaml.safe_load((REPO / "config.yaml").read_text())["datasets"][args.dataset]
    root = (REPO / entry["root"]).resolve()
    max_vertices = section_defaults("evaluate")["bij_max_vertices"]
    lines = [
        "# Bij on a large mesh: all vertices against evaluate's random subset",
        "",
        f"`{command_line()}` at commit {commit()}; load: {args.load}.",
        "",
        f"Each shape mapped to itself: forward moved by a smooth random field of mean {args.shift} sqrt(area) and "
        "projected to the surface, backward the identity, so every round trip error is that vertex's "
        f"displacement. Subset: `evaluate.bij_max_vertices` = {max_vertices} (seed 0), one thread.",
        "",
        "| shape | vertices | Bij, all vertices | s | Bij, subset | s | subset / all - 1 |",
        "|---|---|---|---|---|---|---|",
    ]
    for shape in args.shape:
        V, F = read_mesh(adapter(entry["adapter"]).mesh_path(root, shape))
        forward = shifted_map(V, F, args.shift)
        ident = M.identity_map(len(V), F)
        solver = GeodesicSolver(V, F, t_coef=M.T_COEF)
        subset = M.bijectivity_sample(len(V), max_vertices)
        t0 = time.perf_counter()
        part = M.bijectivity(V, F, F, forward, ident, vertices=subset, solver=solver)
        t_part = time.perf_counter() - t0
        if len(V) <= args.whole_max_vertices:
            t0 = time.perf_counter()
            whole = M.bijectivity(V, F, F, forward, ident, solver=solver)
            t_whole = time.perf_counter() - t0
            whole_cells = f"{whole.bij:.5f} | {t_whole:.0f} | {part.bij:.5f} | {t_part:.0f} | {part.bij / whole.bij - 1:+.2%}"
        else:
            per_vertex = t_part / len(part.vertices)
            whole_cells = (f"not run | ~{per_vertex * len(V):.0f} (estimated: {1000 * per_vertex:.1f} ms a vertex) | "
                           f"{part.bij:.5f} | {t_part:.0f} | -")
        lines.append(f"| {shape} | {len(V)} | {whole_cells} |")
        print(lines[-1], flush=True)
    publish(lines, args.out)


if __name__ == "__main__":
    main()
