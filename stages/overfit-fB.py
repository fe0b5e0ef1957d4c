#!/usr/bin/env python
"""overfit-fB (per pair): the neural surface f_B: square -> B fitted to B's seamless parameterisation.

Not implemented yet: this stage exits with an error and writes no artifact."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, not_implemented, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "overfit-fB", "overfit"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {'cut': 'cut-slim artifact of B'}, {'out': 'overfit-fB artifact (.h5)'})

if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, not_implemented(STAGE, "Neural surfaces and map distillation")))
