#!/usr/bin/env python
"""render-views (per shape): renders of the normalised intake mesh on the yaw x roll grid (plus optional
elevation views) from a fixed camera under fixed point lights, with a face-id buffer per view from exact
ray casting, so that lifting image matches to the surface needs no ray casting. A view that shows no
part of the mesh is refused with the shape, the view and the cause."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "render-views", "render_views"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"intake": "intake artifact of the shape (.h5)"}, {"out": "render-views artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.render import run_render_views

    run_render_views(args.intake, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
