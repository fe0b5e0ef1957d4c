#!/usr/bin/env python
"""The pair-figures stage as a standalone script (the work is in nssm/stages/pair_figures.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import pair_figures

if __name__ == "__main__":
    sys.exit(main(pair_figures.SPEC, pair_figures.run, __file__))
