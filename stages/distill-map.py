#!/usr/bin/env python
"""The distill-map stage as a standalone script (the work is in nssm/stages/distill_map.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import distill_map

if __name__ == "__main__":
    sys.exit(main(distill_map.SPEC, distill_map.run, __file__))
