#!/usr/bin/env python
"""The baseline-bim stage as a standalone script (the work is in nssm/stages/baseline_bim.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import baseline_bim

if __name__ == "__main__":
    sys.exit(main(baseline_bim.SPEC, baseline_bim.run, __file__))
