#!/usr/bin/env python
"""evaluate (per pair and method): Acc (mean geodesic error over the ground-truth rows / sqrt(area),
direct and symmetry-tolerant), Bij (A->B->A round trip) and Inv (flipped mapped triangles) of a
dense map -- ours (distill-map) or a baseline's -- plus cumulative error curves."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "evaluate", "evaluate"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(
    parser,
    {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B",
     "map": "artifact holding the dense maps (distill-map or baseline-*)"},
    {"out": "evaluate artifact (.h5)"},
)
parser.add_argument("--map-stage", default="distill-map",
                    help="stage that wrote --map (distill-map, baseline-zoomout, baseline-icp, baseline-bim)")
parser.add_argument("--adapter", required=True, help="dataset adapter (ground-truth format): toy, faust_r, shrec07, ...")
parser.add_argument("--dataset-root", type=Path, required=True, help="dataset folder")
parser.add_argument("--method", default=None,
                    help="method name recorded in the artifact (default: nssm for distill-map, else the stage's suffix)")
parser.add_argument("--src", required=True, help="source shape name")
parser.add_argument("--tgt", required=True, help="target shape name")


def work(args, params, fingerprint):
    from nssm.evaluation import run_evaluate

    run_evaluate(args.intake_a, args.intake_b, args.map, args.map_stage, args.adapter, args.dataset_root,
                 args.src, args.tgt, args.out, params, fingerprint, method=args.method)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
