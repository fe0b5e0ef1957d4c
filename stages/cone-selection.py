#!/usr/bin/env python
"""cone-selection (per pair): three corresponding, well separated cones from the fuzzy matches, by
bipartite matching on the face x face count matrix."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "cone-selection", "cone_selection"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "matches": "lift-matches artifact of the pair"}, {"out": "cone-selection artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.stage_param import run_cone_selection

    run_cone_selection(args.intake_a, args.intake_b, args.matches, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
