#!/usr/bin/env python
"""render-views (per shape): offscreen renders of the normalised mesh on the yaw x roll grid, with a
face-id and a barycentric buffer per view so that lifting needs no ray casting.

Not implemented yet: this stage exits with an error and writes no artifact."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, not_implemented, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "render-views", "render_views"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {'intake': 'intake artifact of the shape'}, {'out': 'render-views artifact (.h5)'})

if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, not_implemented(STAGE, "Views and fuzzy semantic matches")))
