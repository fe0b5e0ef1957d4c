#!/usr/bin/env python
"""Print the fuzzy-match quality of every pair whose lift-matches artifact exists.

    python bench/bench_match_quality.py --dataset faust_r [--results results] [--limit N] [--out table.md]

Errors are geodesic distances on the target divided by sqrt(area), against the dataset's ground truth.
"""

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main():
    import numpy as np
    import yaml

    from nssm.config import validate_config
    from nssm.data.datasets import read_pairs
    from match_quality import pair_match_quality

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", default="toy")
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--config", type=Path, default=REPO / "config.yaml")
    parser.add_argument("--limit", type=int, default=0)
    parser.add_argument("--out", type=Path, help="also write the table (markdown) here")
    args = parser.parse_args()
    config = validate_config(yaml.safe_load(args.config.read_text()))
    entry = config["datasets"][args.dataset]
    root = Path(entry["root"]) if Path(entry["root"]).is_absolute() else REPO / entry["root"]
    pairs_path = Path(entry["pairs"]) if Path(entry["pairs"]).is_absolute() else REPO / entry["pairs"]
    rows = ["| pair | matches | mean | median | <=0.05 | <=0.1 | mutual mean | shift |", "|---|---|---|---|---|---|---|---|"]
    means = []
    for src, tgt in read_pairs(pairs_path, args.limit):
        if not (args.results / args.dataset / "pairs" / src / tgt / "lift-matches.h5").exists():
            continue
        q = pair_match_quality(args.results, args.dataset, entry["adapter"], root, src, tgt)
        means.append(q["mean"])
        rows.append(f"| {src} -> {tgt} | {q['n']} | {q['mean']:.3f} | {q['median']:.3f} | {q['le_0.05']:.2f} | "
                    f"{q['le_0.1']:.2f} | {q['mutual_mean']:.3f} | {q['shift']} |")
    if not means:
        sys.exit(f"no lift-matches artifacts under {args.results / args.dataset}")
    rows.append(f"| **mean over {len(means)} pairs** | | **{np.mean(means):.3f}** | | | | | |")
    table = "\n".join(rows)
    print(table)
    if args.out:
        args.out.write_text(table + "\n")


if __name__ == "__main__":
    main()
