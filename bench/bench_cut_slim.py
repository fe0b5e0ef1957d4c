"""Benchmark cone selection + cut + SLIM on FAUST dev pairs and on ~40-50k-face meshes.

Fuzzy matches are synthetic: the ground-truth rows (``corres/*.vts``, 1-based) repeated over 3
"views", each vertex turned into one of its faces, plus 30 % uniformly random noise matches.
The large cases are a FAUST pair subdivided once (midpoint; original vertex ids are kept, so
the ground truth still applies; 40k faces) and SHREC'07 armadillo 281 (50.5k faces, cones by
farthest-point sampling, cut+SLIM only).

Usage: python bench/bench_cut_slim.py [--pairs 4] [--skip-large]
Targets (2 cores): <= 20 s per 5k-vertex pair, <= 90 s per 50k-face shape.

``--shrec07-all`` sweeps every SHREC'07 mesh in ``/work/shared/data/shrec07/Meshes``: intake
(``nssm.data.intake.intake_mesh``, ``intake`` config defaults; genus != 0 meshes are refused and
listed), 3 cones by farthest-point sampling (heat-method geodesics, centre = the first), then
``cut_to_square`` + ``parameterise`` with the ``cut_slim`` config defaults, exactly as
``nssm.stages.cut_slim.run`` calls them. The stage's checks (no flipped triangle, boundary
exactly on the square with the corners at the cones, twins consistent to ``TWIN_TOLERANCE``) are
recomputed on the result. Each mesh runs in its own forked process with a time limit
(``--mesh-timeout``), so a slow or crashing mesh is recorded and the sweep goes on. The FAUST part
is skipped in this mode unless ``--pairs`` is given. Writes ``bench/results/cut_slim_shrec07.md``
(``--out``) and prints it::

    python bench/bench_cut_slim.py --shrec07-all --skip-large
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


from benchlib import publish
from nssm.param.cones import select_cones
from nssm.param.cut import cut_to_square
from nssm.data.meshio import read_mesh
from nssm.param.slim import parameterise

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


SHREC07 = DATA / "shrec07" / "Meshes"


def _mesh_quality(V, F):
    """Smallest triangle angle (degrees), #faces with an angle < 1 degree, relative min edge and area."""
    p = V[F]
    e = [p[:, (k + 1) % 3] - p[:, k] for k in range(3)]
    L = np.stack([np.linalg.norm(x, axis=1) for x in e], 1)
    ang = []
    for k in range(3):  # angle at vertex k between edges k (k->k+1) and k-1 reversed
        a, b = e[k], -e[(k - 1) % 3]
        c = np.einsum("ij,ij->i", a, b) / np.maximum(L[:, k] * L[:, (k - 1) % 3], 1e-300)
        ang.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
    ang = np.stack(ang, 1)
    area = 0.5 * np.linalg.norm(np.cross(e[0], -e[2]), axis=1)
    return {
        "min_angle_deg": float(ang.min()),
        "n_angle_lt_1deg": int((ang.min(axis=1) < 1.0).sum()),
        "min_area_rel": float(area.min() / area.mean()),
        "edge_ratio": float(L.max() / L.min()),
    }


def _stage_checks(cut, param):
    """The checks ``parameterise`` enforces for the cut-slim stage, recomputed on its result."""
    from nssm.param.cut import CORNER_A, CORNER_B, CORNER_B2, CORNER_C, TWIN_TOLERANCE, twin_residual
    from nssm.param.slim import signed_areas

    uv, F = param.uv, np.asarray(cut.F, np.int64)
    b, bc = np.asarray(cut.boundary, np.int64), np.asarray(cut.boundary_uv, np.float64)
    n_flipped = int((signed_areas(uv, F) <= 0).sum())
    boundary_err = float(np.abs(uv[b] - bc).max())
    on_square = float(np.abs(np.abs(uv[b]).max(axis=1) - 1.0).max())
    corner_err = float(np.abs(uv[cut.corners] - np.stack([CORNER_A, CORNER_B, CORNER_C, CORNER_B2])).max())
    twin_err = twin_residual(uv, cut)
    problems = []
    if n_flipped:
        problems.append(f"{n_flipped} flipped")
    if not np.isfinite(uv).all():
        problems.append("non-finite uv")
    if max(boundary_err, on_square, corner_err) > 1e-12:
        problems.append(f"boundary off square {max(boundary_err, on_square, corner_err):.3g}")
    if twin_err > TWIN_TOLERANCE:
        problems.append(f"twins off {twin_err:.3g}")
    return n_flipped, max(boundary_err, on_square, corner_err), twin_err, problems


def shrec07_mesh(path, out):
    """Intake + FPS cones + cut + SLIM of one mesh; fills ``out`` (a dict) as it goes."""
    from nssm.config import section_defaults
    from nssm.errors import InputMeshError
    from nssm.data.intake import intake_mesh
    from nssm.geometry.topology import surface_area

    t_all = time.perf_counter()
    V0, F0 = read_mesh(path)
    out.update(input_vertices=len(V0), input_faces=len(F0), vertices=len(V0), faces=len(F0))  # until intake
    t0 = time.perf_counter()
    try:
        mesh = intake_mesh(V0, F0, path, section_defaults("intake"))
    except InputMeshError as e:
        out.update(status="refused", error=e.defect, intake_s=time.perf_counter() - t0)
        return out
    V, F = mesh.vertices, mesh.faces
    out.update(vertices=len(V), faces=len(F), intake_s=time.perf_counter() - t0,
               repairs=";".join(f"{r['repair']}x{r['count']}" for r in mesh.repairs), **_mesh_quality(V, F))
    t0 = time.perf_counter()
    cones = farthest_cones(V, F)
    centre = 0
    out["cones_s"] = time.perf_counter() - t0
    out["cones"] = cones.tolist()
    params = section_defaults("cut_slim")
    t0 = time.perf_counter()
    cut = cut_to_square(V, F, cones, centre)  # as nssm.stages.cut_slim.run
    out["cut_s"] = time.perf_counter() - t0
    out["cut_path_len"] = len(cut.path0) + len(cut.path1)
    out["status"] = "cut"
    t0 = time.perf_counter()
    param = parameterise(cut, max_iters=params["slim_max_iterations"], rel_tol=params["slim_rel_tol"],
                         soft_p=params["slim_soft_p"], tutte_reweight_iterations=params["tutte_reweight_iterations"])
    out["param_s"] = time.perf_counter() - t0
    r = param.report
    n_flipped, boundary_err, twin_err, problems = _stage_checks(cut, param)
    out.update(
        status="laid out", n_flipped=n_flipped, boundary_err=boundary_err, twin_err=twin_err,
        valid=not problems, problems="; ".join(problems), fallback=bool(r.fallback), fallback_reason=r.fallback_reason,
        iters=r.slim_iterations, sym_dir=r.symmetric_dirichlet, tutte_min_area=r.tutte_min_signed_area,
        min_area=r.min_signed_area, soft_p=r.slim_soft_p, drift=r.boundary_drift,
        area_p90=r.area_distortion["p90"], conf_p90=r.conformal_distortion["p90"],
        cone_sep=float(_min_cone_separation(V, F, cones) / np.sqrt(surface_area(V, F))),
    )
    out["seconds"] = time.perf_counter() - t_all
    return out


def _min_cone_separation(V, F, cones):
    import potpourri3d as pp

    solver = pp.MeshHeatMethodDistanceSolver(V, F)
    return min(float(solver.compute_distance(int(cones[i]))[int(cones[j])]) for i in range(3) for j in range(i + 1, 3))


def _shrec07_worker(path, conn):
    import traceback

    out = {}
    t0 = time.perf_counter()
    try:
        shrec07_mesh(path, out)
    except Exception as e:  # record and go on
        out["error"] = f"{type(e).__name__}: {e}"
        out["traceback"] = traceback.format_exc(limit=4)
        out["status"] = "failed" if out.get("status") != "cut" else "failed (param)"
    out.setdefault("seconds", time.perf_counter() - t0)
    conn.send(out)
    conn.close()


def run_shrec07_all(timeout, out_path, only=None):
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    paths = sorted(SHREC07.glob("*.off"), key=lambda p: int(p.stem))
    if only:
        paths = [p for p in paths if p.stem in set(only)]
    t_start = time.perf_counter()
    rows = []
    for i, path in enumerate(paths):
        recv, send = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_shrec07_worker, args=(path, send))
        t0 = time.perf_counter()
        proc.start()
        send.close()
        row = None
        if recv.poll(timeout):
            try:
                row = recv.recv()
            except EOFError:
                row = None
        proc.join(5)
        if proc.is_alive():
            proc.kill()
            proc.join()
        if row is None:
            why = f"timeout after {timeout:.0f} s" if proc.exitcode in (None, -9) else f"worker died (exit {proc.exitcode})"
            row = {"status": "failed", "error": why, "seconds": time.perf_counter() - t0}
        row["mesh"] = path.stem
        rows.append(row)
        flag = row.get("error") or (f"{row['n_flipped']} flipped" if row.get("n_flipped") else "")
        print(f"[{i + 1}/{len(paths)}] {path.stem}: {row['status']} {row.get('faces', '')} faces "
              f"{row['seconds']:.1f} s {flag}", flush=True)
    total = time.perf_counter() - t_start
    publish([shrec07_markdown(rows, total)], out_path)
    return rows


def _f(v, fmt=".3g"):
    if v is None or v == "":
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, fmt)
    return str(v)


def shrec07_markdown(rows, total):
    import os
    import platform

    refused = [r for r in rows if r["status"] == "refused"]
    accepted = [r for r in rows if r["status"] != "refused"]
    laid = [r for r in rows if r["status"] == "laid out"]
    valid = [r for r in laid if r["valid"]]
    flipped = [r for r in laid if r["n_flipped"]]
    fallback = [r for r in laid if r["fallback"]]
    failed = [r for r in rows if r["status"].startswith("failed")]
    cmd = "nice -n 5 .venv/bin/python " + " ".join(sys.argv) if os.getpriority(os.PRIO_PROCESS, 0) > 0 else \
        ".venv/bin/python " + " ".join(sys.argv)
    L = ["# cut + SLIM on every SHREC'07 dev mesh (FPS cones)", "",
         f"Command: `{cmd}`  ", f"Host: {platform.node()}, {os.cpu_count()} CPUs (shared), "
         f"{time.strftime('%Y-%m-%d %H:%M')}; total wall time {total:.0f} s ({total / 60:.1f} min)", "",
         "Pipeline per mesh: `read_mesh` -> `intake_mesh(section_defaults('intake'))` -> 3 cones by farthest-point "
         "sampling (heat geodesics; cone0 = farthest from vertex 0 = centre, then farthest from the chosen set) -> "
         "`cut_to_square(V, F, cones, 0)` -> `parameterise(cut, **cut_slim defaults)` as in "
         "`nssm.stages.cut_slim.run`; the stage checks (0 flipped, boundary on the square to 1e-12, corners, "
         "twins to 1e-9) recomputed on the returned uv. `seconds` = the whole mesh (read, intake, cones, cut, SLIM).",
         "", "## Summary", "",
         "| count | value |", "|---|---|",
         f"| meshes | {len(rows)} |",
         f"| refused by intake | {len(refused)} |",
         f"| accepted (genus 0) | {len(accepted)} |",
         f"| laid out | {len(laid)} |",
         f"| flip-free and valid (stage checks) | {len(valid)} |",
         f"| with flipped triangles | {len(flipped)} |",
         f"| SLIM fell back to Tutte | {len(fallback)} |",
         f"| failed (error raised) | {len(failed)} |", ""]
    if refused:
        L += ["### Refused by intake", "", "| mesh | faces | error |", "|---|---|---|"]
        L += [f"| {r['mesh']} | {r.get('input_faces', '')} | {r['error']} |" for r in refused]
        L.append("")
    if failed:
        L += ["### Failed", "", "| mesh | faces | stage | error |", "|---|---|---|---|"]
        L += [f"| {r['mesh']} | {r.get('faces', '')} | {r['status']} | {r['error']} |" for r in failed]
        L.append("")
    if fallback or flipped or (len(valid) < len(laid)):
        L += ["### Fallback / invalid", "", "| mesh | fallback reason | problems |", "|---|---|---|"]
        L += [f"| {r['mesh']} | {r['fallback_reason']} | {r['problems']} |" for r in laid
              if r["fallback"] or not r["valid"]]
        L.append("")
    slow = sorted([r for r in rows if r["status"] != "refused"], key=lambda r: -r["seconds"])[:5]
    L += ["### Slowest", ""] + [f"- {r['mesh']}: {r.get('faces', '?')} faces, {r['seconds']:.1f} s "
                                f"(cut {_f(r.get('cut_s'))} s, param {_f(r.get('param_s'))} s)" for r in slow] + [""]
    cols = ["mesh", "vertices", "faces", "seconds", "cones_s", "cut_s", "param_s", "iters", "n_flipped", "valid",
            "fallback", "sym_dir", "area_p90", "conf_p90", "tutte_min_area", "min_area", "cone_sep",
            "min_angle_deg", "n_angle_lt_1deg", "twin_err", "repairs", "status", "error"]
    L += ["## Per mesh", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        L.append("| " + " | ".join(_f(r.get(c)) for c in cols) + " |")
    L += ["", "Columns: `sym_dir` symmetric Dirichlet of the final map (4 = isometry); `area_p90`/`conf_p90` "
          "90th percentile of area / conformal distortion; `tutte_min_area`, `min_area` smallest UV triangle "
          "(square area 4) of the Tutte start and of the result; `cone_sep` smallest geodesic distance between "
          "two cones / sqrt(area); `min_angle_deg`, `n_angle_lt_1deg` smallest 3D triangle angle and faces with "
          "an angle below 1 degree (intake mesh).", ""]
    return "\n".join(L)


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
    ap.add_argument("--pairs", type=int, default=None,
                    help="number of FAUST dev pairs (pairs.txt order; default 4, or 0 with --shrec07-all)")
    ap.add_argument("--skip-large", action="store_true",
                    help="skip the 40k/50k-face FAUST-subdivided and armadillo cases (not the --shrec07-all sweep)")
    ap.add_argument("--shrec07-all", action="store_true", help="cut+SLIM every SHREC'07 mesh intake accepts")
    ap.add_argument("--mesh-timeout", type=float, default=1800.0, help="seconds per mesh in --shrec07-all")
    ap.add_argument("--only", nargs="*", help="--shrec07-all: only these mesh ids")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "cut_slim_shrec07.md"),
                    help="--shrec07-all: markdown output")
    args = ap.parse_args()
    if args.pairs is None:
        args.pairs = 0 if args.shrec07_all else 4
    if args.shrec07_all:
        run_shrec07_all(args.mesh_timeout, args.out, args.only)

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
    if rows:
        print_table(rows)


if __name__ == "__main__":
    main()
