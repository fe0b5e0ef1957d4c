"""Which criterion for ``intake.up_axis: match`` picks an up axis of the target that the ground truth agrees with.

For each pair, the source goes through intake as the workflow runs it (``match`` against its reference, where it
has one); the target is scored on its six signed axes by each criterion below, and the ground truth's rigid fit
gives the **tilt** (degrees, as in bench_up_match.py) of every axis. A criterion fails a pair where the axis it picks
is tilted more than 45 degrees (on its side or upside down: align's yaw search cannot undo it).

Criteria (all but the last are align's surface criterion, the best of the grid yaws about +Y, with ``match``'s
WKS):
- ``base``: what intake does (position weight 0.5, normal weight 1, 1500 samples, 20 yaws);
- ``pw0.25`` / ``pw1``: position weight 0.25 / 1; ``nw0`` / ``nw2``: normal weight 0 / 2; ``n3000``: 3000 samples;
- ``yaw36``: 36 yaws; ``refined``: the count at the yaw align's refinement reaches from the 3 best grid yaws;
- ``cons0.1`` / ``cons0.2``: WKS-only best buddies (independent of the rotation), counted where their positions
  agree within 0.1 / 0.2 (normalised units) at the best of 36 yaws.
``oracle`` is the least tilted axis. Intake results, samples and scores are cached in ``--cache`` (empty it after
changing a criterion).

    python bench/bench_up_criteria.py --sets shrec07:0-16 shrec07_extra:0-44 --cache /tmp/up_cache \\
        --out bench/results/up_criteria_shrec07.md

No timing is recorded, so the load does not matter.
"""

import argparse
import pickle
import sys
from pathlib import Path

import numpy as np

from benchlib import REPO, command_line, commit, dev_rows, publish
from bench_up_match import TILTED_DEG, ground_truth_ids, rigid_fit, tilt_deg

sys.path.insert(0, str(REPO))

JOINT = {"base": (1500, 0.5, 1.0, 20), "pw0.25": (1500, 0.25, 1.0, 20), "pw1": (1500, 1.0, 1.0, 20),
         "nw0": (1500, 0.5, 0.0, 20), "nw2": (1500, 0.5, 2.0, 20), "n3000": (3000, 0.5, 1.0, 20),
         "yaw36": (1500, 0.5, 1.0, 36)}  # samples, position weight, normal weight, yaws
CONSENSUS = {"cons0.1": 0.1, "cons0.2": 0.2}


def consensus(sa: dict, sb: dict, R: np.ndarray, radius: float) -> int:
    """WKS best buddies of the two sample sets whose positions agree within ``radius`` with B turned by ``R``,
    at the best of 36 yaws."""
    from nssm.matching.matches import rot_y

    da, db = sa["descriptor"], sb["descriptor"]
    d = (da**2).sum(1)[:, None] + (db**2).sum(1)[None] - 2 * da @ db.T
    ab, ba = d.argmin(1), d.argmin(0)
    m = np.flatnonzero(ba[ab] == np.arange(len(da)))
    pa, pb = sa["points"][m], sb["points"][ab[m]] @ R.T
    return max(int((np.linalg.norm(pa @ rot_y(10.0 * s).T - pb, axis=1) < radius).sum()) for s in range(36))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", nargs="+", required=True, help="DATASET:ROWS, e.g. shrec07:0-16")
    ap.add_argument("--cache", type=Path, required=True, help="folder for intake results and samples")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    from nssm.config import section_defaults, stage_params
    from nssm.data.datasets import adapter, orientation_references, read_pairs
    from nssm.data.intake import _UP_AXES, intake_mesh
    from nssm.data.meshio import read_mesh
    from nssm.errors import NssmError
    from nssm.matching.matches import joint_best_buddies, surface_alignment, surface_samples
    from nssm.views.features import wave_kernel_signature

    vit = section_defaults("vit_features")
    args.cache.mkdir(parents=True, exist_ok=True)

    def cached(key, make):
        path = args.cache / f"{key}.pkl"
        if path.exists():
            return pickle.loads(path.read_bytes())
        value = make()
        path.write_bytes(pickle.dumps(value))
        return value

    def samples(result, n):
        V = np.asarray(result.vertices, np.float64)
        lo, hi = V.min(0), V.max(0)
        V = (V - 0.5 * (lo + hi)) / float((hi - lo).max())  # as match_up_axis normalises
        wks = wave_kernel_signature(V, result.faces, vit["embedded_n_eigenpairs"], vit["embedded_n_descriptors"])
        return surface_samples(V, result.faces, wks, n)

    names = [*JOINT, "refined", *CONSENSUS]
    def score_axes(a, b, xa, yb, sa, sb):
        """Tilt of each axis of B and every criterion's score of it."""
        tilt, scores = {}, {name: {} for name in names}
        for axis, R in _UP_AXES.items():
            tilt[axis] = tilt_deg(rigid_fit(a.vertices[xa], b.vertices[yb] @ R.T))
            for name, (n, pw, nw, n_yaw) in JOINT.items():
                s = sb[n]
                turned = {"points": s["points"] @ R.T, "normals": s["normals"] @ R.T, "descriptor": s["descriptor"]}
                scores[name][axis] = float(surface_alignment(sa[n], turned, n_yaw, pw, nw, 0)[0].max())
            s = sb[1500]
            turned = {"points": s["points"] @ R.T, "normals": s["normals"] @ R.T, "descriptor": s["descriptor"]}
            yaw = surface_alignment(sa[1500], turned, 20, 0.5, 1.0, 3)[2]
            scores["refined"][axis] = float(joint_best_buddies(sa[1500], turned, yaw, 0.5, 1.0)[0])
            for name, radius in CONSENSUS.items():
                scores[name][axis] = float(consensus(sa[1500], s, R, radius))
        return tilt, scores

    records = []
    for spec in args.sets:
        dataset, rows = spec.split(":")
        cfg, entry, chosen = dev_rows(dataset, rows)
        params = stage_params(cfg, "intake", dataset)
        references = orientation_references(read_pairs(entry["pairs"], 0))
        mesh_of = adapter(entry["adapter"])

        def intake(shape, rule):
            def make():
                ref = references.get(shape) if rule == "match" else None
                ref_result = intake(ref, "match") if ref else None
                if ref and ref_result is None:
                    return None
                try:
                    V, F = read_mesh(mesh_of.mesh_path(entry["root"], shape))
                    reference = (ref_result.vertices, ref_result.faces) if ref_result is not None else None
                    return intake_mesh(V, F, shape, {**params, "up_axis": rule}, reference=reference)
                except NssmError as exc:
                    print(f"{shape}: refused: {str(exc).splitlines()[0]}", file=sys.stderr)
                    return None
            return cached(f"{dataset}_{shape}_{rule.replace('+', 'p')}", make)

        for row, half, src, tgt in chosen:
            a, b = intake(src, "match"), intake(tgt, "+Y")  # B in its input frame: the axes are turned below
            if a is None or b is None:
                records.append({"set": dataset, "row": row, "half": half, "pair": f"{src} -> {tgt}", "refused": True})
                continue
            x_ids, y_ids = ground_truth_ids(entry["adapter"], entry["root"], src, tgt)
            xa, yb = a.vertex_from_input[x_ids], b.vertex_from_input[y_ids]
            keep = (xa >= 0) & (yb >= 0)
            sa = {n: cached(f"{dataset}_{src}_samples{n}", lambda n=n: samples(a, n)) for n in (1500, 3000)}
            sb = {n: cached(f"{dataset}_{tgt}_samplesY{n}", lambda n=n: samples(b, n)) for n in (1500, 3000)}
            tilt, scores = cached(f"{dataset}_{src}_{tgt}_scores",
                                  lambda: score_axes(a, b, xa[keep], yb[keep], sa, sb))
            picked = {name: tilt[max(_UP_AXES, key=lambda ax: (scores[name][ax], -list(_UP_AXES).index(ax)))]
                      for name in names}
            picked["oracle"] = min(tilt.values())
            records.append({"set": dataset, "row": row, "half": half, "pair": f"{src} -> {tgt}", "picked": picked})
            print(dataset, row, src, "->", tgt, {k: round(v) for k, v in picked.items()}, file=sys.stderr, flush=True)

    columns = [*names, "oracle"]

    def summary(dataset, half):
        got = [r for r in records if r["set"] == dataset and r["half"] == half and not r.get("refused")]
        cells = []
        for name in columns:
            t = np.array([r["picked"][name] for r in got])
            cells.append(f"{int((t > TILTED_DEG).sum())} ({np.median(t):.0f})" if len(t) else "")
        return f"| {dataset} | {half} | {len(got)} | " + " | ".join(cells) + " |"

    sets = list(dict.fromkeys(r["set"] for r in records))
    lines = [f"# Up-axis criteria for intake.up_axis match: {', '.join(args.sets)}", "",
             f"`{command_line()}` at commit {commit()}. Tilt: degrees the ground truth's rigid fit turns +Y by, for the "
             f"axis of the target each criterion picks (see the script's docstring); a pair fails beyond "
             f"{TILTED_DEG:.0f}. Cells of the summary: pairs failed (median tilt).", "",
             "| set | half | pairs | " + " | ".join(columns) + " |", "|---|---|---|" + "---|" * len(columns),
             *[summary(s, h) for s in sets for h in ("tune", "report")], "",
             "| set | row | half | pair | " + " | ".join(columns) + " |", "|---|---|---|---|" + "---|" * len(columns)]
    for r in records:
        cells = (["refused by intake"] + [""] * (len(columns) - 1) if r.get("refused")
                 else [f"{r['picked'][c]:.0f}" for c in columns])
        lines.append(f"| {r['set']} | {r['row']} | {r['half']} | {r['pair']} | " + " | ".join(cells) + " |")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
