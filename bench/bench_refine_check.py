"""Is refine-map's ground-truth-free check right? ZoomOut from our map with the check switched off.

For pairs whose distill-map artifacts exist (a finished batch), runs the spectral part of refine-map
(:func:`nssm.maps.refine.refine_dense_maps`) with and without the check and scores the vertex maps against
the ground truth: where the check rejects, the unchecked map should be worse than ours.

    python bench/bench_refine_check.py --results /tmp/r/results --dataset tosca_noniso \
        --pairs 8_gorilla_01:8_man_01,8_gorilla_01:8_man_02 --out bench/results/refine_check_tosca.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

from benchlib import command_line, publish

REPO = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--pairs", required=True, help="src:tgt,src:tgt,...")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()

    import subprocess

    import yaml

    from nssm.evaluation import metrics
    from nssm.geometry.geodesics import GeodesicSolver
    from nssm.artifact import read_artifact
    from nssm.config import stage_params, validate_config
    from nssm.evaluation.evaluate import load_ground_truth
    from nssm.maps.refine import RefineParams, refine_dense_maps

    cfg = validate_config(yaml.safe_load((REPO / "config.yaml").read_text()))
    entry = cfg["datasets"][args.dataset]
    root = Path(entry["root"]) if Path(entry["root"]).is_absolute() else REPO / entry["root"]
    p = stage_params(cfg, "refine_map", args.dataset)
    checked = RefineParams(k_init=p["k_init"], k_final=p["k_final"], step=p["step"],
                           max_inv_increase=p["max_inv_increase"], max_displacement=p["max_displacement"])
    unchecked = RefineParams(k_init=p["k_init"], k_final=p["k_final"], step=p["step"], max_inv_increase=1e9,
                             max_displacement=1e9)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    lines = [f"# refine-map's check on {args.dataset}", "", f"`{command_line()}` at commit {commit}.", "",
             "Acc (direct) of our distilled map, of ZoomOut's vertex map started from it, and what the check decided "
             "(inversions: 3D test; displacement: mean distance between the two maps' images / sqrt(area)).", "",
             "| pair | ours (distill-map) | ZoomOut from ours, unchecked | displacement A->B | check |", "|---|---|---|---|---|"]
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

        free = refine_dense_maps(VA, FA, VB, FB, mab, mba, unchecked)
        decision = refine_dense_maps(VA, FA, VB, FB, mab, mba, checked)
        zo = metrics.vertex_map_to_dense(free["vertex_ab"], len(VB), FB)
        lines.append(f"| {src} -> {tgt} | {acc(mab):.4f} | {acc(zo):.4f} | {free['displacement_ab']:.3f} | "
                     f"{decision['reason_ab']} |")
        print(lines[-1], flush=True)
    publish(lines, args.out)


if __name__ == "__main__":
    main()
