#!/usr/bin/env python
"""figures (per pair; a reporting step, not a pipeline stage): the pictures to check first when a map
looks wrong. Writes into --out-dir: cones_cut_A.png / cones_cut_B.png (front render with the three
cones, same colour for corresponding cones, the centre a star, and the two cut paths), uv_A.png /
uv_B.png (cut-slim layout, corners a, b, c, b'), transfer.png and transfer_A.ply / transfer_B.ply
(A coloured by position, B by those colours pulled back through the B->A map)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE = "figures"
parser = stage_parser(STAGE, __doc__, None)
add_io(
    parser,
    {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "cones": "cone-selection artifact",
     "cut_a": "cut-slim artifact of A", "cut_b": "cut-slim artifact of B", "map": "our final map: refine-map (or distill-map) artifact"},
    {"out_dir": "folder for the figure files (created if missing)"},
)
parser.add_argument("--resolution", type=int, default=512, help="render side in pixels (default 512)")
parser.add_argument("--yfov-deg", type=float, default=5.0, help="vertical field of view of the renders (default 5)")
parser.add_argument("--camera-distance", type=float, default=15.0, help="camera distance (default 15)")


def work(args, params, fingerprint):
    from nssm.figures import run_figures

    run_figures(args.intake_a, args.intake_b, args.cones, args.cut_a, args.cut_b, args.map, args.out_dir,
                resolution=args.resolution, yfov_deg=args.yfov_deg, camera_distance=args.camera_distance)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, None, work))
