#!/usr/bin/env python
"""Cost of the dinov2 backend per rendered view: onnxruntime inference of an exported ViT at 448 px.

Weights do not change the cost, so without real weights this exports a random-weight model of the
same architecture first (``scripts/export_dinov2_onnx.py --random-weights``). Times ``--images``
calls of ``Dinov2Onnx.features`` (keys of the exported blocks, CLS saliency) per thread count, after
one warm-up call; wall and process CPU time per image. Record the machine's load beside the numbers.

    python bench/bench_dinov2.py [--onnx models/dinov2_vits14.onnx] [--images 10] [--threads 1 2]
"""

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

from benchlib import command_line, publish

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--onnx", type=Path, help="exported model (default: export a random-weight ViT-S/14 to /tmp)")
    ap.add_argument("--arch", default="vits14")
    ap.add_argument("--resolution", type=int, default=448)
    ap.add_argument("--images", type=int, default=10)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "dinov2.md")
    args = ap.parse_args()
    onnx = args.onnx
    if onnx is None:
        onnx = Path("/tmp") / f"nssm_bench_{args.arch}_random.onnx"
        if not onnx.is_file():
            subprocess.run([sys.executable, str(REPO / "scripts" / "export_dinov2_onnx.py"), "--arch", args.arch,
                            "--random-weights", "--out", str(onnx)], check=True)
    from nssm.views.dinov2 import Dinov2Onnx

    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, size=(args.images, args.resolution, args.resolution, 3), dtype=np.uint8)
    load_before = os.getloadavg()
    rows = []
    for threads in args.threads:
        model = Dinov2Onnx(onnx, threads=threads)
        model.features(images[0])
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for image in images:
            model.features(image)
        wall = (time.perf_counter() - wall0) / len(images)
        cpu = (time.process_time() - cpu0) / len(images)
        rows.append((threads, wall, cpu))
        print(f"{threads} threads: {wall:.2f} s wall, {cpu:.2f} s CPU per image", flush=True)
    load_after = os.getloadavg()
    out = [f"# dinov2 backend: onnxruntime cost per {args.resolution} px view", "", "```",
           command_line(), "```", "",
           f"Model {onnx.name} ({args.arch}); {os.cpu_count()} cores; 1-minute load average {load_before[0]:.2f} before, "
           f"{load_after[0]:.2f} after.", "",
           "| threads | wall per image (s) | CPU per image (s) |", "|---|---|---|"]
    out += [f"| {t} | {w:.2f} | {c:.2f} |" for t, w, c in rows]
    publish(out, args.out)


if __name__ == "__main__":
    main()
