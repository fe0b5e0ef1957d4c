#!/usr/bin/env python
"""The cone-selection stage as a standalone script (the work is in nssm/stages/cone_selection.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import cone_selection

if __name__ == "__main__":
    sys.exit(main(cone_selection.SPEC, cone_selection.run, __file__))
