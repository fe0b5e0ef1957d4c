#!/usr/bin/env python
"""The export-map stage as a standalone script (the work is in nssm/stages/export_map.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import export_map

if __name__ == "__main__":
    sys.exit(main(export_map.SPEC, export_map.run, __file__))
