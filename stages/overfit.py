#!/usr/bin/env python
"""The overfit stage as a standalone script (the work is in nssm/stages/overfit.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import overfit

if __name__ == "__main__":
    sys.exit(main(overfit.SPEC, overfit.run, __file__))
