#!/usr/bin/env python
"""The baseline-icp stage as a standalone script (the work is in nssm/stages/baseline_icp.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import baseline_icp

if __name__ == "__main__":
    sys.exit(main(baseline_icp.SPEC, baseline_icp.run, __file__))
