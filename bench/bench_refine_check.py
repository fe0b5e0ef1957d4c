"""Is refine-map's ground-truth-free check right, and which ZoomOut start is better? Unchecked ZoomOut from our map.

For pairs whose distill-map artifacts exist (a finished batch), runs the spectral part of refine-map
(:func:`nssm.maps.refine.refine_dense_maps`) with the check switched off, once per start (``--starts``), and
scores the vertex maps against the ground truth beside our map and, where its artifact exists, the
``zoomout`` baseline (pyFM's README run, unguided). The check's decision (config.yaml's thresholds) is shown
per start: where it rejects, the unchecked map should be worse than ours.

    python bench/bench_refine_check.py --results /tmp/r/results --dataset tosca_noniso \
        --pairs 8_gorilla_01:8_man_01,8_gorilla_01:8_man_02 --out bench/results/refine_check_tosca.md
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from benchlib import command_line, publish

REPO = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--pairs", required=True, help="src:tgt,src:tgt,...")
    parser.add_argument("--starts", nargs="+", default=["guided", "our_map"], help="refine_map.start values")
    parser.add_argument("--area-normalize", choices=["on", "off", "both"], default="on",
                        help="refine_map.area_normalize per column: on (the default's), off, or both side by side")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()

    import subprocess

    import yaml

    from nssm.evaluation import metrics
    from nssm.geometry.geodesics import GeodesicSolver
    from nssm.artifact import read_artifact
    from nssm.config import stage_params, validate_config
    from nssm.evaluation.evaluate import load_ground_truth
    from nssm.config import typed_params
    from nssm.geometry.triangles import face_areas
    from nssm.maps.refine import RefineParams, accept_refinement, refine_dense_maps

    cfg = validate_config(yaml.safe_load((REPO / "config.yaml").read_text()))
    entry = cfg["datasets"][args.dataset]
    root = Path(entry["root"]) if Path(entry["root"]).is_absolute() else REPO / entry["root"]
    checked = typed_params(RefineParams, stage_params(cfg, "refine_map", args.dataset))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    lines = [f"# refine-map's starts and check on {args.dataset}", "", f"`{command_line()}` at commit {commit}.", "",
             "Acc (direct) of our distilled map, of ZoomOut's vertex map A -> B per start with the check off, and of "
             "the `zoomout` baseline (pyFM's README run, no guidance) where its artifact exists. Per start, the "
             "displacement (mean distance between the images under our map and ZoomOut's / sqrt(area)) and the "
             f"check's decision with config.yaml's thresholds (max_inv_increase {checked.max_inv_increase}, "
             f"max_displacement {checked.max_displacement}).", ""]
    areas = {"on": [True], "off": [False], "both": [False, True]}[args.area_normalize]
    variants = [(s, a) for s in args.starts for a in areas]

    def label(start, area):
        return start + ("" if args.area_normalize == "on" else (", unit areas" if area else ", raw areas"))

    if args.area_normalize != "on":
        lines[-2] += (" Unit areas: both shapes scaled to area 1 before ZoomOut (refine_map.area_normalize, the "
                      "default); raw: as given. Area ratio: area(A) / area(B).")
    head = ["pair"] + (["area ratio"] if args.area_normalize != "on" else []) + ["ours (distill-map)"]
    head += [f"{label(*v)} (unchecked)" for v in variants] + ["zoomout baseline"]
    head += [f"{label(*v)}: displacement, check" for v in variants]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    base = args.results / args.dataset
    for pair in args.pairs.split(","):
        src, tgt = pair.split(":")
        a = read_artifact(base / "shapes" / src / "intake.h5", "intake")
        b = read_artifact(base / "shapes" / tgt / "intake.h5", "intake")
        d = read_artifact(base / "pairs" / src / tgt / "distill-map.h5", "distill-map")
        VA, FA, VB, FB = a["vertices"], a["faces"], b["vertices"], b["faces"]
        truth = load_ground_truth(entry["adapter"], root, src, tgt, a, b)
        solver = GeodesicSolver(VB, FB, t_coef=metrics.T_COEF)
        mab, mba = (d["map_ab_face"], d["map_ab_bary"]), (d["map_ba_face"], d["map_ba_bary"])

        def acc(dense):
            return metrics.accuracy(VB, FB, dense, truth.x, truth.y, truth.y_sym, solver=solver).acc

        accs, checks = [], []
        for start, area in variants:
            free = refine_dense_maps(VA, FA, VB, FB, mab, mba, dataclasses.replace(
                checked, start=start, area_normalize=area, max_inv_increase=1e9, max_displacement=1e9))
            _, reason = accept_refinement(free["inv_ab_before"], free["inv_ab_after"], free["displacement_ab"], checked)
            accs.append(f"{acc(metrics.vertex_map_to_dense(free['vertex_ab'], len(VB), FB)):.4f}")
            checks.append(f"{free['displacement_ab']:.3f}, {reason}")
        zo_path = base / "pairs" / src / tgt / "baseline-zoomout.h5"
        zo = "-"
        if zo_path.exists():
            z = read_artifact(zo_path, "baseline-zoomout")
            zo = f"{acc((z['map_ab_face'], z['map_ab_bary'])):.4f}"
        ratio = [f"{face_areas(VA, FA).sum() / face_areas(VB, FB).sum():.2f}"] if args.area_normalize != "on" else []
        lines.append("| " + " | ".join([f"{src} -> {tgt}", *ratio, f"{acc(mab):.4f}", *accs, zo, *checks]) + " |")
        print(lines[-1], flush=True)
    publish(lines, args.out)


if __name__ == "__main__":
    main()
