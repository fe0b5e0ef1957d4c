#!/usr/bin/env python
"""Known-yaw benchmark of the surface alignment method (align.method surface, the embedded default).

Each FAUST dev shape is turned about +Y by every grid multiple k * 360/n_yaw degrees and, to test
yaws between grid steps, by k * 360/n_yaw + ``--offset`` degrees; the turned copy goes through
intake (which recentres and rescales it), gets its own WKS, and is aligned against the unturned
shape with the config's align parameters. Expected: the grid step nearest to the applied yaw.
Unlike the view method, a quarter turn is not a re-indexing of the same views here: the surface
samples, centroid and scale of the turned copy are recomputed from its own mesh.

Pairs of different shapes are in bench/bench_batch_summary.py (against the ground truth's yaw).

    python bench/bench_align_surface.py [--shapes tr_reg_000 tr_reg_008] [--offset 7] [--out ...]
"""

import argparse
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

from benchlib import command_line, publish

import numpy as np
import yaml

from nssm.config import section_defaults, validate_config
from nssm.views.features import wave_kernel_signature
from nssm.data.intake import intake_mesh
from match_quality import nearest_shift, yaw_error_deg
from nssm.matching.matches import surface_alignment, surface_samples, yaw_difference_deg
from nssm.data.meshio import read_mesh
from nssm.geometry.rotations import rot_y as _rot_y

DATA = REPO.parent / "shared" / "data" / "faust_r" / "vtx_5k"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shapes", nargs="+", default=["tr_reg_000", "tr_reg_008"])
    ap.add_argument("--offset", type=float, default=7.0, help="degrees added to every grid yaw in the second sweep")
    ap.add_argument("--n-yaw", type=int, default=20)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "align_surface.md")
    args = ap.parse_args()
    config = validate_config(yaml.safe_load((REPO / "config.yaml").read_text()))
    align, feats = config["align"], config["vit_features"]
    intake_params = section_defaults("intake")
    n = args.n_yaw
    step = 360.0 / n

    def samples(V, F):
        r = intake_mesh(V, F, "bench", intake_params)
        wks = wave_kernel_signature(r.vertices, r.faces, feats["embedded_n_eigenpairs"], feats["embedded_n_descriptors"])
        return surface_samples(r.vertices, r.faces, wks, align["surface_samples"])

    rows, t0 = [], time.perf_counter()
    for name in args.shapes:
        V, F = read_mesh(DATA / f"{name}.off")
        reference = samples(V, F)
        for offset in (0.0, args.offset):
            for k in range(n):
                yaw = k * step + offset
                turned = samples(V @ _rot_y(yaw).T, F)
                t = time.perf_counter()
                scores, shift, refined = surface_alignment(reference, turned, n, align["surface_position_weight"],
                                                           align["surface_normal_weight"],
                                                           align["surface_refine_candidates"])
                seconds = time.perf_counter() - t
                expected = nearest_shift(yaw, n)
                ordered = np.sort(scores)[::-1]
                rows.append((name, offset, k, expected, shift, yaw_error_deg(shift, n, yaw),
                             yaw_difference_deg(refined, yaw), ordered[0] / max(ordered[1], 1), seconds))
                print(rows[-1], flush=True)

    out = ["# Surface alignment: known yaw", "", "```", command_line(), "```", "",
           f"align parameters: {dict((k, v) for k, v in align.items())}; WKS {feats['embedded_n_descriptors']} energies "
           f"from {feats['embedded_n_eigenpairs']} eigenpairs; {n} yaw steps of {step:g} deg.", "",
           "| shape | yaw offset from the grid (deg) | cases | exact (nearest grid step) | median error of the refined yaw (deg) | "
           "max error of the refined yaw (deg) | median margin | seconds per alignment (median) |",
           "|---|---|---|---|---|---|---|---|"]
    for name in args.shapes:
        for offset in (0.0, args.offset):
            sel = [r for r in rows if r[0] == name and r[1] == offset]
            out.append(f"| {name} | {offset:g} | {len(sel)} | {sum(r[3] == r[4] for r in sel)} | "
                       f"{np.median([r[6] for r in sel]):.2f} | {max(r[6] for r in sel):.2f} | "
                       f"{np.median([r[7] for r in sel]):.3f} | {np.median([r[8] for r in sel]):.2f} |")
    misses = [r for r in rows if r[3] != r[4]]
    out += ["", f"Misses: {len(misses)} of {len(rows)}" + (":" if misses else "."), ""]
    out += [f"- {r[0]} turned {r[2] * step + r[1]:g} deg: shift {r[4]} (expected {r[3]}), refined yaw off by {r[6]:.1f} deg"
            for r in misses]
    out += ["", f"{time.perf_counter() - t0:.0f} s in all.", ""]
    publish(out, args.out)


if __name__ == "__main__":
    main()
