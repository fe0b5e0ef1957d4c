#!/usr/bin/env python
"""baseline-bim (per pair): Blended Intrinsic Maps from the results stored with the dataset (TOSCA
non-isometric: vtx_5k/maps/BIM.zip, BIM/<src>_<tgt>.map and BIM/<tgt>_<src>.map), translated to intake
numbering as dense maps the evaluate stage scores exactly like ours. Nothing is recomputed."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE = "baseline-bim"
parser = stage_parser(STAGE, __doc__, None)
add_io(parser, {"intake_a": "intake artifact of A", "intake_b": "intake artifact of B",
                "archive": "the dataset's BIM map archive (BIM.zip)"},
       {"out": "baseline-bim artifact (.h5)"})
parser.add_argument("--src", required=True, help="source shape name (as in the archive's member names)")
parser.add_argument("--tgt", required=True, help="target shape name")


def work(args, params, fingerprint):
    from nssm.baseline_bim import run_bim

    run_bim(args.intake_a, args.intake_b, args.archive, args.src, args.tgt, args.out, params, fingerprint)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, None, work))
