#!/usr/bin/env python
"""evaluate (per pair): Acc, Bij and Inv of the dense map against the dataset's ground truth.

Not implemented yet: this stage exits with an error and writes no artifact."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, not_implemented, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "evaluate", "evaluate"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {'intake_a': 'intake artifact of A', 'intake_b': 'intake artifact of B', 'map': 'distill-map artifact of the pair'}, {'out': 'evaluate artifact (.h5)'})
parser.add_argument("--adapter", required=True, help="dataset adapter (ground-truth format)")
parser.add_argument("--dataset-root", type=Path, required=True, help="dataset folder")
parser.add_argument("--src", required=True, help="source shape name")
parser.add_argument("--tgt", required=True, help="target shape name")

if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, not_implemented(STAGE, "Evaluation, benchmarks, baselines and the report")))
