#!/usr/bin/env python
"""Print the console summary of a run: per pair and method Acc / Bij / Inv (from every evaluate-*.h5
present), the map each evaluation scored, the figures and the HTML report.

    python scripts/summary.py [--results results] [--config config.yaml] [--dataset toy] [--report PAGE]

--config is the workflow's config (or the resolved one the report rule writes); --dataset (repeatable)
picks datasets, default the ones its `run` names.
"""

import argparse
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv=None):
    import yaml

    from nssm.report.summary import config_pairs, summary_text

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=None, help="results folder (default: the config's)")
    parser.add_argument("--config", type=Path, default=REPO / "config.yaml", help="the run's config (YAML)")
    parser.add_argument("--dataset", action="append", default=None, help="a dataset to summarise (repeatable)")
    parser.add_argument("--report", type=Path, default=None, help="the HTML report to name")
    parser.add_argument("--repo", type=Path, default=REPO, help="folder that relative pair lists start from")
    args = parser.parse_args(argv)
    config = yaml.safe_load(args.config.read_text())
    results = args.results if args.results is not None else Path(config.get("results", "results"))
    print(summary_text(results, config_pairs(config, args.repo, args.dataset), args.report), end="")


if __name__ == "__main__":
    main()
