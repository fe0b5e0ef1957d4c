#!/usr/bin/env python
"""The vit-features stage as a standalone script (the work is in nssm/stages/vit_features.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import vit_features

if __name__ == "__main__":
    sys.exit(main(vit_features.SPEC, vit_features.run, __file__))
