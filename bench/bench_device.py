"""Seconds of the training loops on each device this machine has (the config key ``device``, nssm.accel).

On a finished pair folder (cut-slim-A/B.h5, lift-matches.h5, overfit-fB.h5) this times, at the stages'
default settings, a few hundred iterations of overfit-fB's loop (B's neural surface), distill-map's loop
(h against that surface) and refine-map's second distillation (a fresh h on B's piecewise-linear layout),
on the CPU with one torch thread and, where torch sees one, on the GPU; then the GPU's loss curves against
the CPU's (the same batches, so they agree up to floating point). Prints the table and records it with
``--out``.

    python bench/bench_device.py --pair /tmp/budget/faust_r/pairs/tr_reg_002/tr_reg_007 \
        --load "nothing else running" --out bench/results/device.md

Run it with nothing else on the machine (say what ran in ``--load``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from benchlib import command_line, commit, pair_layouts_and_matches, publish

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pair", type=Path, required=True, help="a finished pair folder")
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--load", default="not stated")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    import torch

    from nssm.accel import device_name
    from nssm.config import section_defaults
    from nssm.maps.distill import distill
    from nssm.maps.neural_surface import FrozenSurface, SurfaceSamples, overfit, read_surface
    from nssm.stages.distill_map import distill_params
    from nssm.stages.overfit import overfit_params, surface_config
    from nssm.stages.refine_map import refine_distill_params

    torch.set_num_threads(1)
    cut_a, cut_b, matches = pair_layouts_and_matches(args.pair)
    samples = SurfaceSamples(cut_b.uv, cut_b.faces, cut_b.xyz)  # what overfit-fB fits
    o, d, r = section_defaults("overfit"), section_defaults("distill_map"), section_defaults("refine_map")
    n = args.iterations
    fit = dataclasses.replace(overfit_params(o), iterations=n, check_every=0, checkpoint_every=0)
    h = dataclasses.replace(distill_params(d), iterations=n, outlier_every=0, checkpoint_every=0)
    h2 = dataclasses.replace(refine_distill_params(r, d, warm_start=False), iterations=n, outlier_every=0,
                             checkpoint_every=0)

    def loops(device):
        f_b = FrozenSurface(read_surface(args.pair / "overfit-fB.h5", "B"))
        return {
            "overfit-fB": lambda: overfit(samples, surface_config(o), fit, seed=0, progress=False, device=device),
            "distill-map": lambda: distill(cut_a, cut_b, matches, h, seed=0, progress=False, surfaces=(None, f_b),
                                           device=device),
            "refine-map (second distillation)": lambda: distill(cut_a, cut_b, matches, h2, seed=0, progress=False,
                                                                device=device),
        }

    devices = [torch.device("cpu")] + ([torch.device("cuda")] if torch.cuda.is_available() else [])
    rates, curves = {}, {}
    for device in devices:
        for name, run in loops(device).items():
            t = time.perf_counter()
            result = run()
            rates[name, device.type] = n / (time.perf_counter() - t)
            curves[name, device.type] = np.asarray(result.losses["total"])
            print(f"{name} on {device_name(device)}: {rates[name, device.type]:.1f} it/s", flush=True)
    gpu = "cuda" if len(devices) > 1 else None
    lines = [
        "# Training loops per device", "",
        f"`{command_line()}` at commit {commit()}; load: {args.load}; torch {torch.__version__}"
        + (f", GPU {torch.cuda.get_device_name(0)}" if gpu else ", no CUDA device (CPU only)") + ".", "",
        f"Pair {args.pair.parent.name} -> {args.pair.name}; {n} iterations of each loop at the stages' defaults "
        "(no checks, outlier drops or checkpoints inside the timed loops); the CPU with 1 torch thread. The first "
        "run on each device includes its warm-up.", "",
        "| loop | CPU it/s |" + (" GPU it/s | GPU / CPU | loss curves, largest relative difference |" if gpu else ""),
        "|---|---|" + ("---|---|---|" if gpu else ""),
    ]
    for name in dict.fromkeys(n for n, _ in rates):
        row = f"| {name} | {rates[name, 'cpu']:.1f} |"
        if gpu:
            a, b = curves[name, "cpu"], curves[name, gpu]
            rel = float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1e-12)))
            row += f" {rates[name, gpu]:.1f} | {rates[name, gpu] / rates[name, 'cpu']:.2f} | {rel:.1e} |"
        lines.append(row)
    publish(lines, args.out)


if __name__ == "__main__":
    main()
