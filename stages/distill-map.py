#!/usr/bin/env python
"""distill-map (per pair): the seamless map h of the square distilled from the fuzzy matches (L1
matches, fold, cones, seamless boundary, Jacobian smoothness; outliers dropped as it goes), and the
final dense maps A -> B and B -> A. Checkpoints beside the output; a killed run resumes."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "distill-map", "distill_map"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"cut_a": "cut-slim artifact of A", "cut_b": "cut-slim artifact of B",
                "matches": "lift-matches artifact of the pair"}, {"out": "distill-map artifact (.h5)"})
parser.add_argument("--surface-a", type=Path, metavar="PATH", help="overfit-fA artifact (surface: neural with neural_smoothness: surface_map)")
parser.add_argument("--surface-b", type=Path, metavar="PATH", help="overfit-fB artifact (surface: neural only)")


def work(args, params, fingerprint):
    from nssm.stage_distill import run_distill_map

    run_distill_map(args.cut_a, args.cut_b, args.matches, args.out, params, args.threads, fingerprint,
                    args.surface_a, args.surface_b)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
