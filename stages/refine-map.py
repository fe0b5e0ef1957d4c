#!/usr/bin/env python
"""The refine-map stage as a standalone script (the work is in nssm/stages/refine_map.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import refine_map

if __name__ == "__main__":
    sys.exit(main(refine_map.SPEC, refine_map.run, __file__))
