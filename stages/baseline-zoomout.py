#!/usr/bin/env python
"""baseline-zoomout (per pair): the ZoomOut baseline (pyFM), A -> B and B -> A, as dense maps that
the evaluate stage scores exactly like ours. ``--preset readme`` (method zoomout): pyFM's README quick
start, 30x30 with the orientation term, ZoomOut to 100; ``--preset paper`` (method zoomout_paper): the
NSSM paper's setting, a WKS-fitted 4x4 map refined to 50x50 (nssm/baselines.py has both)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE = "baseline-zoomout"
parser = stage_parser(STAGE, __doc__, None)
add_io(parser, {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B"},
       {"out": "baseline-zoomout artifact (.h5)"})
parser.add_argument("--preset", choices=["readme", "paper"], default="readme",
                    help="readme: pyFM's quick start (method zoomout); paper: the NSSM paper's setting (zoomout_paper)")


def work(args, params, fingerprint):
    from nssm.baselines import run_zoomout

    run_zoomout(args.intake_a, args.intake_b, args.out, params, fingerprint, preset=args.preset)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, None, work))
