#!/usr/bin/env python
"""The align stage as a standalone script (the work is in nssm/stages/align.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import align

if __name__ == "__main__":
    sys.exit(main(align.SPEC, align.run, __file__))
