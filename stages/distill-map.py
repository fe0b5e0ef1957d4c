#!/usr/bin/env python
"""distill-map (per pair): the seamless map h of the square distilled from the fuzzy matches, and the
final dense map A -> B and B -> A.

Not implemented yet: this stage exits with an error and writes no artifact."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, not_implemented, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "distill-map", "distill_map"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {'cut_a': 'cut-slim artifact of A', 'cut_b': 'cut-slim artifact of B', 'surface_a': 'overfit-fA artifact', 'surface_b': 'overfit-fB artifact', 'matches': 'lift-matches artifact', 'cones': 'cone-selection artifact'}, {'out': 'distill-map artifact (.h5)'})

if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, not_implemented(STAGE, "Neural surfaces and map distillation")))
