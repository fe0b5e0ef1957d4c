#!/usr/bin/env python
"""cut-slim (per pair, for A and for B): cut through the cones to a disk and map it seamlessly onto the
square [-1,1]^2 with SLIM."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "cut-slim", "cut_slim"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"intake": "intake artifact of the shape", "cones": "cone-selection artifact of the pair"}, {"out": "cut-slim artifact (.h5)"})
parser.add_argument("--side", choices=["A", "B"], required=True, help="which shape of the pair (A = source)")


def work(args, params, fingerprint):
    from nssm.stage_param import run_cut_slim

    run_cut_slim(args.intake, args.cones, args.side, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
