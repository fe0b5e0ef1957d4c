#!/usr/bin/env python
"""The render-views stage as a standalone script (the work is in nssm/stages/render_views.py); --help lists its arguments."""

import sys

from nssm.cli import main
from nssm.stages import render_views

if __name__ == "__main__":
    sys.exit(main(render_views.SPEC, render_views.run, __file__))
