#!/usr/bin/env python
"""The lift-matches stage as a standalone script (the work is in nssm/stages/lift_matches.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import lift_matches

if __name__ == "__main__":
    sys.exit(main(lift_matches.SPEC, lift_matches.run, __file__))
