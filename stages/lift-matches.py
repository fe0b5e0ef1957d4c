#!/usr/bin/env python
"""lift-matches (per pair): per view pair, cosine-similarity argmax matches between foreground patches
(union of both directions), lifted to (face, barycentric) on both shapes.

Not implemented yet: this stage exits with an error and writes no artifact."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, not_implemented, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "lift-matches", "lift_matches"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {'views_a': 'render-views artifact of A', 'views_b': 'render-views artifact of B', 'features_a': 'vit-features artifact of A', 'features_b': 'vit-features artifact of B', 'align': 'align artifact of the pair'}, {'out': 'lift-matches artifact (.h5)'})

if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, not_implemented(STAGE, "Views and fuzzy semantic matches")))
