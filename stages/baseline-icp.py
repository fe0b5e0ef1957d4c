#!/usr/bin/env python
"""baseline-icp (per pair): nearest neighbour after our alignment, as the paper compares. A is rotated
about +Y by the yaw the align stage chose, rigidly registered to B by ICP (trimesh; rotation +
translation, optionally a uniform scale), then every vertex of A goes to its closest point on B and
every vertex of B to its closest point on registered A, as dense maps the evaluate stage scores."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "baseline-icp", "baseline_icp"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B",
                "align": "align artifact of the pair (its yaw rotates A)"},
       {"out": "baseline-icp artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.baseline_icp import run_icp

    run_icp(args.intake_a, args.intake_b, args.align, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
