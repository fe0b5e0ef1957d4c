"""What an iteration of refine-map's second distillation costs, and what would make it cheaper.

refine-map's second distillation (a fresh h onto B's new layout, B's piecewise-linear surface, 4000
iterations) is the largest cost of a pair (`bench/results/pair_budget.md`). This times the same loop (:func:`nssm.maps.distill.distill` with refine-map's default
settings) on a finished pair's cut-slim layouts and fuzzy matches, one torch thread, for a few hundred
iterations, with one setting changed at a time; then the torch profiler's top operators of the default.
Accuracy is not measured here: each alternative's effect on the maps needs a batch
(`bench/results/refine_h_width_faust_r.md` for the width).

    python bench/bench_refine_iteration.py --pair /tmp/budget/faust_r/pairs/tr_reg_002/tr_reg_007 \
        --load "2 idle cores" --out bench/results/refine_iteration.md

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
    ap.add_argument("--pair", type=Path, required=True, help="a finished pair folder (cut-slim-A/B.h5, lift-matches.h5)")
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3, help="turns of the cases (the median is reported)")
    ap.add_argument("--load", default="not stated")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    import torch

    from nssm.config import section_defaults
    from nssm.maps.distill import MapNetConfig, distill
    from nssm.stages.refine_map import refine_distill_params

    torch.set_num_threads(1)
    cut_a, cut_b, matches = pair_layouts_and_matches(args.pair)
    r, d = section_defaults("refine_map"), section_defaults("distill_map")
    # B laid out again (refine-map's default path): a fresh h, so distill-map's warm-up; no outlier drops or
    # checkpoints inside the timed loops
    base = dataclasses.replace(refine_distill_params(r, d, warm_start=False), iterations=args.iterations,
                               outlier_every=0, checkpoint_every=0)
    width = r["h_width"]
    cases = [
        ("refine-map's defaults", base, width),
        (f"n_matches {base.n_matches // 4}", dataclasses.replace(base, n_matches=base.n_matches // 4), width),
        (f"n_domain {base.n_domain // 2}", dataclasses.replace(base, n_domain=base.n_domain // 2), width),
        (f"h_width {width // 2}", base, width // 2),
    ]
    distill(cut_a, cut_b, matches, dataclasses.replace(base, iterations=10), seed=0, progress=False)  # warm-up
    # the cases take turns, `repeats` times: this machine's speed drifts by a quarter within an hour, and a ratio
    # of rates measured minutes apart would carry that drift
    rates = {name: [] for name, _, _ in cases}
    for _ in range(args.repeats):
        for name, params, w in cases:
            t = time.perf_counter()
            distill(cut_a, cut_b, matches, params, seed=0, progress=False, model_config=MapNetConfig(width=w))
            rates[name].append(params.iterations / (time.perf_counter() - t))
            print(f"{name}: {rates[name][-1]:.1f} it/s", flush=True)
    rows = [(name, float(np.median(r)), min(r), max(r)) for name, r in rates.items()]
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        distill(cut_a, cut_b, matches, dataclasses.replace(base, iterations=40), seed=0, progress=False,
                model_config=MapNetConfig(width=width))
    ops = sorted(prof.key_averages(), key=lambda e: -e.self_cpu_time_total)[:6]
    total = sum(e.self_cpu_time_total for e in prof.key_averages())
    lines = [
        "# Cost of an iteration of refine-map's second distillation", "",
        f"`{command_line()}` at commit {commit()}; load: {args.load}.", "",
        f"Pair {args.pair.parent.name} -> {args.pair.name} "
        f"({len(cut_a.faces)} and {len(cut_b.faces)} faces, {len(matches['src_face'])} fuzzy matches as the matches); "
        f"{args.iterations} iterations each, 1 torch thread, the cases in turn {args.repeats} times (median, and the "
        f"range). At the default rate refine-map's "
        f"{r['iterations']} iterations take {r['iterations'] / rows[0][1]:.0f} s.", "",
        "| setting | it/s (median) | range | x the default |", "|---|---|---|---|",
        *(f"| {name} | {rate:.1f} | {lo:.1f}-{hi:.1f} | {rate / rows[0][1]:.2f} |" for name, rate, lo, hi in rows), "",
        "Where the default's time goes (torch profiler, 40 iterations, self CPU time):", "",
        "| operator | share |", "|---|---|",
        *(f"| {e.key} | {100 * e.self_cpu_time_total / total:.0f} % |" for e in ops),
    ]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
