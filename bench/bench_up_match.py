"""How well each intake.up_axis rule makes a pair's two shapes stand alike, judged by the ground truth.

For every pair of the chosen rows, both shapes go through intake as the workflow runs it: once with
``up_axis: auto`` (each shape's longest side) and once with ``up_axis: match`` (each shape turned to
stand like its reference, orientation_references over the whole pair list, references first). The
ground truth's corresponding points, in the two normalised frames, give the rigid rotation between the
shapes (a least-squares fit); its **tilt** is the angle it turns +Y by. Align only searches a yaw about
+Y, so a tilt near 0 is what the later stages need and 90 or 180 means one shape lies on its side or
stands on its head relative to the other. "best" is the smallest tilt any of the six signed axes of the
target could give with the source's frame as it is (where the last rule is match). A rule ``X+upright`` is
``up_axis: X`` followed by ``intake.upright: pose`` (a person lying down stood up by the pose model).

    python bench/bench_up_match.py --dataset shrec07 --rows 0-16 --out bench/results/up_match_shrec07.md

No timing is recorded, so the load does not matter.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from benchlib import REPO, command_line, commit, dev_rows, publish

sys.path.insert(0, str(REPO))

UPRIGHT = "+upright"  # a rule with this suffix: that up_axis, then intake.upright (pose) as the stage runs it
TILTED_DEG = 45.0  # a pair beyond this is on its side or upside down: align's yaw cannot fix it


def ground_truth_ids(dataset: str, root: Path, src: str, tgt: str):
    """Corresponding vertex ids (input numbering) of the pair, from the ground truth of ``dataset`` (an adapter's
    name: shrec07_extra reads shrec07's)."""
    from nssm.data import groundtruth as gt

    if dataset == "shrec07":
        rows = gt.shrec07_gt(root, int(src), int(tgt))
    elif dataset == "shrec19":
        rows = gt.shrec19_gt(root, src, tgt)
    else:
        rows = getattr(gt, f"{dataset}_gt")(root, src, tgt)
    return rows[0], rows[1]


def rigid_fit(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The rotation R with R p ~ q (rows paired), least squares."""
    p, q = p - p.mean(0), q - q.mean(0)
    u, _, vt = np.linalg.svd(q.T @ p)
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt


def tilt_deg(rotation: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(rotation[1, 1], -1.0, 1.0))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--rows", required=True, help="0-based rows of the pair list: 0-16 or 0,3,7")
    ap.add_argument("--rules", nargs="+", default=["auto", "match"],
                    help="up_axis values to compare (match last: 'best' is measured on its frames); a value with "
                         f"the suffix {UPRIGHT} (e.g. +Z{UPRIGHT}) also stands a person lying down up, as "
                         "intake.upright does")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    from nssm.config import stage_params
    from nssm.data.datasets import adapter, orientation_references, read_pairs
    from nssm.data.intake import _UP_AXES, intake_mesh, stand_up_a_person
    from nssm.data.meshio import read_mesh
    from nssm.errors import NssmError

    cfg, entry, chosen = dev_rows(args.dataset, args.rows)
    params = stage_params(cfg, "intake", args.dataset)
    references = orientation_references(read_pairs(entry["pairs"], 0))
    mesh_of = adapter(entry["adapter"])
    results: dict[tuple[str, str], object] = {}

    def intake(shape: str, rule: str):
        key = (shape, rule)
        if key not in results:
            try:
                V, F = read_mesh(mesh_of.mesh_path(entry["root"], shape))
                base = rule.removesuffix(UPRIGHT)
                ref = references.get(shape) if base == "match" else None
                ref_result = intake(ref, rule) if ref is not None else None
                if ref is not None and ref_result is None:
                    raise NssmError(f"its reference {ref} was refused")
                reference = (ref_result.vertices, ref_result.faces) if ref_result is not None else None
                results[key] = intake_mesh(V, F, shape, {**params, "up_axis": base}, reference=reference)
                if rule.endswith(UPRIGHT):  # as the intake stage does after the up axis
                    results[key] = stand_up_a_person(results[key], {**params, "upright": "pose"}, REPO)[0]
            except NssmError as exc:
                print(f"{shape} ({rule}): refused: {str(exc).splitlines()[0]}", file=sys.stderr)
                results[key] = None
        return results[key]

    rules = args.rules
    rows, tilts = [], {**{rule: [] for rule in rules}, "best": []}
    for row, half, src, tgt in chosen:
        got = {rule: (intake(src, rule), intake(tgt, rule)) for rule in rules}
        if any(r is None for pair in got.values() for r in pair):
            rows.append(f"| {row} | {half} | {src} -> {tgt} | refused by intake |" + " |" * (len(rules) + 2))
            continue
        x_ids, y_ids = ground_truth_ids(entry["adapter"], entry["root"], src, tgt)
        cells, ref, scores = [], "-", "-"
        for rule in rules:
            a, b = got[rule]
            xa, yb = a.vertex_from_input[x_ids], b.vertex_from_input[y_ids]
            keep = (xa >= 0) & (yb >= 0)
            fit = rigid_fit(a.vertices[xa[keep]], b.vertices[yb[keep]])
            tilts[rule].append(tilt_deg(fit))
            cells.append(f"{a.up_axis}{' stood up' * a.stood_up} / {b.up_axis}{' stood up' * b.stood_up}: "
                         f"{tilts[rule][-1]:.1f}")
            if rule.removesuffix(UPRIGHT) == "match" and rule == rules[-1]:
                # the six axes B could take, with A's frame fixed: undo B's own rotation, apply each
                own = _UP_AXES[b.up_axis]
                tilts["best"].append(min(tilt_deg(R @ own.T @ fit) for R in _UP_AXES.values()))
                ref = ", ".join(f"{s} <- {references[s]}" for s in (src, tgt) if s in references) or "-"
                scores = "; ".join(f"{s}: " + ", ".join(f"{k} {v}" for k, v in r.up_axis_scores.items())
                                   for s, r in ((src, a), (tgt, b)) if r.up_axis_scores) or "-"
        best = f"{tilts['best'][-1]:.1f}" if tilts["best"] else "-"
        rows.append(f"| {row} | {half} | {src} -> {tgt} | {ref} | {' | '.join(cells)} | {best} | {scores} |")

    def summary(rule):
        t = np.array(tilts[rule])
        return (f"| {rule} | {len(t)} | {np.median(t):.1f} | {t.max():.1f} | {int((t > TILTED_DEG).sum())} |"
                if len(t) else f"| {rule} | 0 | | | |")

    lines = [f"# Up axis rules on {args.dataset}, rows {args.rows}", "",
             f"`{command_line()}` at commit {commit()}; intake parameters of the dataset with `up_axis` set to "
             "each rule. Tilt: the angle (degrees) the ground truth's rigid fit between the two normalised shapes "
             f"turns +Y by; beyond {TILTED_DEG:.0f} the pair is on its side or upside down, which align's yaw search "
             "cannot undo. best: the smallest tilt any of the target's six signed axes gives with the source's "
             "frame as match left it.", "",
             "| rule | pairs | median tilt | max tilt | pairs tilted > 45 |", "|---|---|---|---|---|",
             *[summary(rule) for rule in [*rules, "best"]], "",
             "| row | half | pair | match: shape <- its reference | "
             + " | ".join(f"{rule}: axes A / B: tilt" for rule in rules) + " | best | match: best buddies per axis |",
             "|---|---|---|---|" + "---|" * len(rules) + "---|---|", *rows]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
