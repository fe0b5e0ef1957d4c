#!/usr/bin/env python
"""overfit-fB (per pair, with distill_map.surface: neural): the neural surface f_B: square -> B, a residual
MLP overfitted to B's seamless cut+SLIM layout (position, normal and seam-twin losses), with its fidelity
report. Checkpoints beside the output; a killed run resumes."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "overfit-fB", "overfit"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"cut": "cut-slim artifact of B"}, {"out": "overfit-fB artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.stage_overfit import run_overfit

    run_overfit(args.cut, args.out, "B", params, args.threads, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
