#!/usr/bin/env python
"""align (per pair): rotation of B about +Y, as a shift on the yaw grid, by view-string matching with
best-buddy counts.

Not implemented yet: this stage exits with an error and writes no artifact."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, not_implemented, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "align", "align"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {'features_a': 'vit-features artifact of the source shape', 'features_b': 'vit-features artifact of the target shape'}, {'out': 'align artifact (.h5)'})

if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, not_implemented(STAGE, "Views and fuzzy semantic matches")))
