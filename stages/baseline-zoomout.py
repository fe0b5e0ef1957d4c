#!/usr/bin/env python
"""The baseline-zoomout stage as a standalone script (the work is in nssm/stages/baseline_zoomout.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import baseline_zoomout

if __name__ == "__main__":
    sys.exit(main(baseline_zoomout.SPEC, baseline_zoomout.run, __file__))
