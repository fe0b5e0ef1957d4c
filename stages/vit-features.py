#!/usr/bin/env python
"""vit-features (per shape): per-patch descriptors and foreground of every view, from the DINOv2 ONNX
model or the embedded backend that needs no downloaded weights.

Not implemented yet: this stage exits with an error and writes no artifact."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # runnable from a checkout without installing

from nssm.cli import add_io, not_implemented, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "vit-features", "vit_features"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {'views': 'render-views artifact of the shape', 'intake': 'intake artifact of the shape'}, {'out': 'vit-features artifact (.h5)'})

if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, not_implemented(STAGE, "Views and fuzzy semantic matches")))
