#!/usr/bin/env python
"""align (per pair): rotation of B about +Y, as a shift on the shared yaw grid, by view-string
matching: the shift maximising the best-buddy counts between the roll-0 views of A and B."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "align", "align"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"features_a": "vit-features artifact of the source shape",
                "features_b": "vit-features artifact of the target shape"}, {"out": "align artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.matching import run_align

    run_align(args.features_a, args.features_b, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
