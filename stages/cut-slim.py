#!/usr/bin/env python
"""The cut-slim stage as a standalone script (the work is in nssm/stages/cut_slim.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import cut_slim

if __name__ == "__main__":
    sys.exit(main(cut_slim.SPEC, cut_slim.run, __file__))
