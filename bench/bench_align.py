#!/usr/bin/env python
"""Benchmark of the views alignment method (view-string matching) with the embedded backend on FAUST dev shapes.

Since the surface method became the embedded default, see bench/bench_align_surface.py (known yaw)
and bench/bench_batch_summary.py (all 97 dev pairs against the ground truth's yaw). Note on (b)
below: the dev pairs are not all co-aligned; the pose-8 shapes face ~100 degrees away (the
ground truth's yaw, match_quality.ground_truth_yaw), so "expected 0" is wrong for them.

(a) Known yaw: each shape is rotated about +Y by every grid multiple k * 360/n_yaw degrees, passed
through intake, its roll-0 view of every yaw is rendered (the views ``align_views`` picks on the
default 20 x 10 grid) and featurised with the embedded backend; ``alignment_scores`` against the
unrotated shape and ``choose_shift`` must give ``-k mod n_yaw``.
(b) Co-aligned dev pairs (FAUST registrations share one pose frame): the expected shift is 0.

As the vit-features stage (nssm.stages.vit_features) does, alignment uses the WKS and camera-normal columns of the embedded
descriptors (``embedded_align_columns``). Prints a markdown table and writes it (with the command
line) to ``--out``.

    python bench/bench_align.py [--shapes tr_reg_010 tr_reg_020] [--pairs 20] [--resolution 448]
"""

import argparse
import sys
import time
from pathlib import Path


from benchlib import command_line, publish

import numpy as np

from nssm.config import section_defaults
from nssm.errors import InputMeshError
from nssm.views.features import align_views, embedded_align_columns, embedded_features
from nssm.data.intake import intake_mesh
from nssm.matching.matches import alignment_scores, choose_shift
from nssm.data.meshio import read_mesh
from nssm.views.render import ViewRenderer, view_rotations

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "faust_r"
RESULTS = Path(__file__).resolve().parent / "results"


def rot_y(deg: float) -> np.ndarray:
    t = np.radians(deg)
    return np.array([[np.cos(t), 0, np.sin(t)], [0, 1.0, 0], [-np.sin(t), 0, np.cos(t)]])


def align_rotations(n_yaw: int, n_roll: int) -> np.ndarray:
    """Rotations of the views align_views picks on the n_yaw x n_roll grid: ``(n_yaw,3,3)``."""
    R, yaw, roll, _ = view_rotations(n_yaw, n_roll)
    return R[align_views(yaw, roll, n_yaw, n_roll)]


def align_descriptors(V, F, rp: dict, fp: dict, R_align: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intake'd mesh -> (align descriptors (n_yaw,gh,gw,E), foreground (n_yaw,gh,gw))."""
    renderer = ViewRenderer(V, F, rp["resolution"], rp["yfov_deg"], rp["camera_distance"], rp["lights"], rp["shadows"])
    face_id = np.stack([renderer.face_ids(R) for R in R_align])  # embedded features need face ids only
    views = {"face_id": face_id, "rotation": R_align, "resolution": rp["resolution"], "yfov_deg": rp["yfov_deg"],
             "camera_distance": rp["camera_distance"]}
    out = embedded_features(V, F, views, fp, progress=False)
    return out["match"][..., embedded_align_columns(fp)], out["foreground"]


def classify(found: int, expected: int, n: int) -> str:
    d = (found - expected) % n
    return "exact" if d == 0 else ("off-by-one" if d in (1, n - 1) else "wrong")


def margin(scores: np.ndarray) -> float:
    s = np.sort(scores)[::-1]
    return float(s[0] / s[1]) if s[1] > 0 else float("inf")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shapes", nargs="*", default=[], help="extra FAUST shapes for (a), e.g. tr_reg_010")
    ap.add_argument("--pairs", type=int, default=20, help="first N pairs of pairs.txt for (b); 0 skips (b)")
    ap.add_argument("--resolution", type=int, default=448)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--out", type=Path, default=RESULTS / "align.md")
    args = ap.parse_args()
    t_start = time.perf_counter()

    rp = {**section_defaults("render_views"), "resolution": args.resolution}
    fp = {**section_defaults("vit_features"), "backend": "embedded"}
    ip = section_defaults("intake")
    n_yaw, n_roll = rp["n_yaw"], rp["n_roll"]
    step = 360.0 / n_yaw
    R_full = align_rotations(n_yaw, n_roll)
    # the check the brief asks for: which roll align_views picks for various n_roll
    roll_check = []
    for nr in (1, 2, n_roll):
        rolls = -90.0 + 180.0 * np.arange(nr) / nr
        j0 = int(np.argmin(np.abs(rolls)))
        same = bool(np.allclose(align_rotations(n_yaw, nr), R_full))
        roll_check.append(f"n_roll={nr}: roll index {j0} ({rolls[j0]:+g} deg), same views as n_roll={n_roll}: {same}")

    def load(name):
        return read_mesh(args.data / "vtx_5k" / f"{name}.off")

    def feats(V, F, name):
        r = intake_mesh(V, F, name, ip)
        return align_descriptors(r.vertices, r.faces, rp, fp, R_full)

    lines = []
    # ---------------------------------------------------------------- (a) known yaw
    shapes = ["tr_reg_000"] + list(args.shapes)
    rows_a, confusion = [], {}
    t_a = time.perf_counter()
    for name in shapes:
        V, F = load(name)
        ref = feats(V, F, name)
        for k in range(n_yaw):
            rot = feats(V @ rot_y(k * step).T, F, f"{name}@{k}")
            scores = alignment_scores(ref[0], ref[1], rot[0], rot[1])
            found, expected = choose_shift(scores), (-k) % n_yaw
            c = classify(found, expected, n_yaw)
            confusion.setdefault(name, {"exact": 0, "off-by-one": 0, "wrong": 0})[c] += 1
            rows_a.append((name, k, expected, found, c, margin(scores), scores[expected] / max(scores.max(), 1)))
            print(f"  {name} k={k:2d} expected {expected:2d} found {found:2d} {c} margin {margin(scores):.3f}",
                  file=sys.stderr, flush=True)
    t_a = time.perf_counter() - t_a

    # ---------------------------------------------------------------- (b) co-aligned pairs
    pairs = [tuple(l.split("\t")[:2]) for l in (args.data / "pairs.txt").read_text().splitlines() if l.strip()]
    pairs = pairs[: args.pairs]
    cache, rows_b, skipped = {}, [], []
    t_b = time.perf_counter()
    for a, b in pairs:
        for name in (a, b):
            if name not in cache:
                try:
                    cache[name] = feats(*load(name), name)
                except InputMeshError as e:  # e.g. tr_reg_015: one non-manifold edge
                    cache[name] = str(e)
        bad = [cache[n] for n in (a, b) if isinstance(cache[n], str)]
        if bad:
            rows_b.append((a, b, -1, "skipped", float("nan"), float("nan")))
            skipped.append(f"{a} -> {b}: {bad[0]}")
            print(f"  {a} {b} skipped: {bad[0]}", file=sys.stderr, flush=True)
            continue
        scores = alignment_scores(cache[a][0], cache[a][1], cache[b][0], cache[b][1])
        found = choose_shift(scores)
        rows_b.append((a, b, found, classify(found, 0, n_yaw), margin(scores), scores[0] / max(scores.max(), 1)))
        print(f"  {a} {b} found {found} {rows_b[-1][3]}", file=sys.stderr, flush=True)
    t_b = time.perf_counter() - t_b

    # ---------------------------------------------------------------- report
    lines.append("# Alignment benchmark (embedded backend, WKS + camera-normal columns)")
    lines.append("")
    lines.append("```")
    lines.append(command_line())
    lines.append("```")
    lines.append("")
    lines.append(f"Resolution {args.resolution} px, {n_yaw} yaws (step {step:g} deg), align descriptors = WKS + "
                 f"camera-normal columns of the embedded features (embedded_align_columns), as the vit-features stage. "
                 f"Only the alignment views are rendered (face ids; rotations of the views align_views picks on the "
                 f"default {n_yaw} x {n_roll} grid).")
    lines.append("")
    lines.append("Roll picked by align_views:")
    lines.append("")
    lines.extend(f"- {c}" for c in roll_check)
    lines.append("")
    lines.append(f"## (a) Known yaw: shape rotated by k x {step:g} deg about +Y, k = 0..{n_yaw - 1}, "
                 f"through intake; expected shift -k mod {n_yaw}")
    lines.append("")
    lines.append("| shape | exact | off-by-one | wrong | fraction exact |")
    lines.append("|---|---|---|---|---|")
    for name, c in confusion.items():
        lines.append(f"| {name} | {c['exact']} | {c['off-by-one']} | {c['wrong']} | {c['exact'] / n_yaw:.2f} |")
    tot = {k: sum(c[k] for c in confusion.values()) for k in ("exact", "off-by-one", "wrong")}
    if len(confusion) > 1:
        lines.append(f"| all | {tot['exact']} | {tot['off-by-one']} | {tot['wrong']} | "
                     f"{tot['exact'] / (n_yaw * len(confusion)):.2f} |")
    lines.append("")
    lines.append("Per rotation (margin = best score / second best; rel = score at the expected shift / best):")
    lines.append("")
    lines.append("| shape | k | expected | found | result | margin | rel |")
    lines.append("|---|---|---|---|---|---|---|")
    for name, k, e, f, c, m, rel in rows_a:
        lines.append(f"| {name} | {k} | {e} | {f} | {c} | {m:.3f} | {rel:.3f} |")
    lines.append("")
    if rows_b:
        cb = {k: sum(r[3] == k for r in rows_b) for k in ("exact", "off-by-one", "wrong", "skipped")}
        n_run = len(rows_b) - cb["skipped"]
        lines.append(f"## (b) Co-aligned dev pairs: first {len(rows_b)} of pairs.txt, expected shift 0")
        lines.append("")
        lines.append("| exact | off-by-one | wrong | skipped | fraction exact (of run) |")
        lines.append("|---|---|---|---|---|")
        lines.append(f"| {cb['exact']} | {cb['off-by-one']} | {cb['wrong']} | {cb['skipped']} | "
                     f"{cb['exact'] / max(n_run, 1):.2f} |")
        lines.append("")
        lines.append("Not exact:")
        lines.append("")
        lines.append("| A | B | found | result | margin | rel |")
        lines.append("|---|---|---|---|---|---|")
        for a, b, f, c, m, rel in rows_b:
            if c not in ("exact", "skipped"):
                lines.append(f"| {a} | {b} | {f} | {c} | {m:.3f} | {rel:.3f} |")
        lines.append("")
        if skipped:
            lines.append("Skipped (intake refused a shape):")
            lines.append("")
            lines.extend(f"- {x}" for x in skipped)
            lines.append("")
        lines.append("All pairs (found shift):")
        lines.append("")
        lines.append("| A | B | found | result | margin | rel |")
        lines.append("|---|---|---|---|---|---|")
        for a, b, f, c, m, rel in rows_b:
            lines.append(f"| {a} | {b} | {f} | {c} | {m:.3f} | {rel:.3f} |")
        lines.append("")
    lines.append(f"Wall time: (a) {t_a:.0f} s, (b) {t_b:.0f} s, total {time.perf_counter() - t_start:.0f} s "
                 f"(2 shared CPU cores).")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
