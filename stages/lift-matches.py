#!/usr/bin/env python
"""lift-matches (per pair): for every view pair (A's view and B's view shifted by the alignment),
cosine-similarity argmax matches between foreground patches in both directions (their union), lifted
from the patch centres to (face, barycentric) on both shapes through the face-id buffers."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "lift-matches", "lift_matches"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"views_a": "render-views artifact of A", "views_b": "render-views artifact of B",
                "features_a": "vit-features artifact of A", "features_b": "vit-features artifact of B",
                "intake_a": "intake artifact of A", "intake_b": "intake artifact of B",
                "align": "align artifact of the pair"}, {"out": "lift-matches artifact (.h5)"})
parser.add_argument("--saliency-threshold", type=float, default=0.05,
                    help="dinov2 only: CLS saliency threshold that picks the PCA sign (vit_features.saliency_threshold)")


def work(args, params, fingerprint):
    from nssm.matching import run_lift_matches

    run_lift_matches(args.views_a, args.views_b, args.features_a, args.features_b, args.intake_a, args.intake_b,
                     args.align, args.out, params, args.saliency_threshold, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
