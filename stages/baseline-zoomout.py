#!/usr/bin/env python
"""baseline-zoomout (per pair): the ZoomOut baseline (pyFM), A -> B and B -> A, as dense maps that
the evaluate stage scores exactly like ours. WKS-fitted 4x4 functional map refined to 50x50."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE = "baseline-zoomout"
parser = stage_parser(STAGE, __doc__, None)
add_io(parser, {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B"},
       {"out": "baseline-zoomout artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.baselines import run_zoomout

    run_zoomout(args.intake_a, args.intake_b, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, None, work))
