#!/usr/bin/env python
"""The intake stage as a standalone script (the work is in nssm/stages/intake.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import intake

if __name__ == "__main__":
    sys.exit(main(intake.SPEC, intake.run, __file__))
