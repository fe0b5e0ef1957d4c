#!/usr/bin/env python
"""The evaluate stage as a standalone script (the work is in nssm/stages/evaluate.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import evaluate

if __name__ == "__main__":
    sys.exit(main(evaluate.SPEC, evaluate.run, __file__))
