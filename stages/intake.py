#!/usr/bin/env python
"""intake (per shape): read a mesh (OFF, OBJ, PLY, STL or SHREC'19 .mat), validate it, apply the safe
repairs the parameters allow (each recorded), normalise it (longest bounding-box side 1, centred,
+Y up) and write the intake artifact. A mesh that cannot be used is refused with the file, the
defect and what to do."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "intake", "intake"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"mesh": "input mesh file (.off, .obj, .ply, .stl, .mat)"}, {"out": "intake artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.intake import run_intake

    run_intake(args.mesh, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
