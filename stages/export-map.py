#!/usr/bin/env python
"""export-map (per pair): the pair's final map in the input files' own numbering, as files a user can
open: map_A_to_B.txt / map_B_to_A.txt (per input vertex: face of the other input file and barycentrics),
map_A_to_B.vts / map_B_to_A.vts (nearest vertex, 1-based), map.npz (the same arrays) and README.txt."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE = "export-map"
parser = stage_parser(STAGE, __doc__, None)
add_io(parser, {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B",
                "map": "artifact holding the final dense maps (refine-map, or distill-map)",
                "mesh_a": "A's input mesh file (the one intake read)", "mesh_b": "B's input mesh file"},
       {"out_dir": "folder for the exported files"})
parser.add_argument("--map-stage", default="refine-map", help="stage that wrote --map (refine-map or distill-map)")


def work(args, params, fingerprint):
    from nssm.export import run_export_map

    run_export_map(args.intake_a, args.intake_b, args.map, args.map_stage, args.mesh_a, args.mesh_b, args.out_dir)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, None, work))
