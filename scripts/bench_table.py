#!/usr/bin/env python
"""Collect a batch's evaluate artifacts into a markdown table (called by `snakemake bench`).

    python scripts/bench_table.py --results results --dataset faust_r --pairs PAIRS --methods nssm zoomout --out T.md
"""

import argparse
from pathlib import Path



def main():
    from nssm.data.datasets import read_pairs
    from nssm.report.collect import collect, markdown_table, stored_readers

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--pairs", type=Path, required=True)
    parser.add_argument("--limit", type=int, default=0)
    parser.add_argument("--methods", nargs="+", default=["nssm", "zoomout"])
    parser.add_argument("--out", type=Path)
    parser.add_argument("--adapter", help="dataset adapter: with --root, lets stored baselines (SHREC'07 BIM) be read")
    parser.add_argument("--root", type=Path, help="dataset folder (for stored baseline results)")
    args = parser.parse_args()
    stored = stored_readers(args.adapter, args.root, args.methods) if args.adapter and args.root else {}
    rows = collect(args.results, args.dataset, read_pairs(args.pairs, args.limit), args.methods, stored=stored)
    table = f"# {args.dataset}: {len(rows)} pairs\n\n" + markdown_table(rows, args.methods)
    print(table)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_name(f".{args.out.name}.tmp")
        tmp.write_text(table)
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
