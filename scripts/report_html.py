#!/usr/bin/env python
"""Write the static HTML report of a batch (called by `snakemake report`; runnable by hand).

    python scripts/report_html.py --results results --config results/bench/faust_r.config.yaml \
        --out results/bench/faust_r.html [--embed-figures]

--config is the resolved configuration of the run (the report rule writes it next to the page); the
page covers the datasets its `run` names, ours and each baseline the config lists. Pairs without an
evaluation are listed with the error of the first stage that failed, read from its log.
"""

import argparse
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv=None):
    from nssm.report.html import load_config, write_report

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=Path("results"), help="results folder of the run")
    parser.add_argument("--config", type=Path, required=True, help="resolved config of the run (YAML or JSON)")
    parser.add_argument("--out", type=Path, required=True, help="the HTML page to write")
    parser.add_argument("--embed-figures", action="store_true",
                        help="embed the per-pair figures as base64 (one self-contained file) instead of linking them")
    parser.add_argument("--repo", type=Path, default=REPO, help="folder that relative dataset paths start from")
    args = parser.parse_args(argv)
    path = write_report(args.results, load_config(args.config), args.out, args.repo, embed_figures=args.embed_figures)
    print(f"report written to {path}")


if __name__ == "__main__":
    main()
