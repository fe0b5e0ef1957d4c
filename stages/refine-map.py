#!/usr/bin/env python
"""refine-map (per pair): ZoomOut started from distill-map's dense maps (both directions, each checked
without ground truth: no orientation reversal, no large move away from our map), then h distilled
again from distill-map's weights with the accepted refined correspondences as matches, so the final
dense maps A -> B and B -> A are seamless and bijective again. Checkpoints beside the output."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "refine-map", "refine_map"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B",
                "cut_a": "cut-slim artifact of A", "cut_b": "cut-slim artifact of B",
                "distill": "distill-map artifact of the pair"}, {"out": "refine-map artifact (.h5)"})
parser.add_argument("--surface-b", type=Path, metavar="PATH",
                    help="overfit-fB artifact (needed when distill-map ran with surface: neural)")


def work(args, params, fingerprint):
    from nssm.stage_refine import run_refine_map

    run_refine_map(args.intake_a, args.intake_b, args.cut_a, args.cut_b, args.distill, args.out, params,
                   args.threads, fingerprint, args.surface_b)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
