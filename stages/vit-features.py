#!/usr/bin/env python
"""vit-features (per shape): per-patch descriptors and foreground of every view, from the DINOv2
ONNX model (backend dinov2) or from the embedded backend that needs no downloaded weights
(intrinsic WKS + view-frame cues); backend auto picks dinov2 when --onnx-path exists."""

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # runnable from a checkout without installing

from nssm.cli import add_io, run_stage, stage_parser  # noqa: E402

STAGE, SECTION = "vit-features", "vit_features"
parser = stage_parser(STAGE, __doc__, SECTION)
add_io(parser, {"views": "render-views artifact of the shape", "intake": "intake artifact of the shape"},
       {"out": "vit-features artifact (.h5)"})


def work(args, params, fingerprint):
    from nssm.features import run_vit_features

    run_vit_features(args.views, args.intake, args.out, params, threads=args.threads, code_fingerprint=fingerprint,
                     root=REPO)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, __file__, parser, SECTION, work))
