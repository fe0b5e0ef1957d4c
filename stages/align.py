#!/usr/bin/env python
"""align (per pair): rotation of B about +Y, as a shift on the shared yaw grid. Method views: the
shift maximising the best-buddy counts between the roll-0 views of A and B (the paper's view
strings). Method surface: best buddies of per-vertex WKS + position + normal on the surfaces,
refined to a continuous yaw. auto: surface for the embedded backend, views for dinov2."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "align", "align"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"features_a": "vit-features artifact of the source shape",
                "features_b": "vit-features artifact of the target shape",
                "intake_a": "intake artifact of the source shape (method surface)",
                "intake_b": "intake artifact of the target shape (method surface)"}, {"out": "align artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.matching import run_align

    run_align(args.features_a, args.features_b, args.out, params, fingerprint, args.intake_a, args.intake_b)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
