#!/usr/bin/env python
"""Measured resources per rule, and the table of what the workflow requests (docs/resources.md).

    python scripts/resources_table.py > docs/resources.md       # table from the snapshot + workflow/resources.yaml
    python scripts/resources_table.py --suggest                 # requests derived from the measured peaks (YAML)
    python scripts/resources_table.py --results toy=results faust=/x/results --snapshot   # add runs to the snapshot

A run is a results folder: <dataset>/benchmarks/** holds Snakemake's benchmark TSVs (s, max_rss,
cpu_time), and the artifact at the same relative path (<dataset>/<rel>.h5) records the stage's own
peak RSS and wall seconds. Benchmark files are matched to rules through the `benchmark:` patterns
in workflow/rules/*.smk, so rules added later are picked up without editing this script.
"""

import argparse
import math
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

from nssm import resources


def benchmark_patterns(rules_dir=REPO / "workflow" / "rules") -> list[tuple[str, re.Pattern]]:
    """(rule, regex of its benchmark file name) for every rule with a `benchmark:` directive."""
    out = []
    for smk in sorted(Path(rules_dir).glob("*.smk")):
        text = smk.read_text()
        for block in re.split(r"^(?=rule \w+:)", text, flags=re.M):
            name = re.match(r"rule (\w+):", block)
            bench = re.search(r"^\s+benchmark:\s*\n\s+(.+)$", block, flags=re.M)
            if not name or not bench:
                continue
            quoted = re.findall(r'"([^"]*)"', bench.group(1))
            if not quoted:
                continue
            # the rules write paths as f-strings: a wildcard there is {{name}}
            filename = quoted[-1].rsplit("/", 1)[-1].replace("{{", "{").replace("}}", "}")
            regex = re.escape(filename)
            regex = re.sub(r"\\\{[^}]*\\\}", "[^/]+", regex)
            out.append((name.group(1), re.compile(regex + "$")))
    return out


def _rule_of(filename: str, patterns) -> str | None:
    # the most specific pattern first (fewest wildcards), e.g. figures.tsv before {x}.tsv
    for rule, regex in sorted(patterns, key=lambda p: p[1].pattern.count("[^/]+")):
        if regex.match(filename):
            return rule
    return None


def _artifact_attrs(path: Path) -> tuple[float, float]:
    import h5py

    try:
        with h5py.File(path, "r") as h5:
            return float(h5.attrs.get("peak_rss_mb", math.nan)), float(h5.attrs.get("wall_seconds", math.nan))
    except (OSError, KeyError, ValueError):
        return math.nan, math.nan


def collect(results: Path, patterns, label: str) -> list[dict]:
    rows = []
    for bench_dir in sorted(Path(results).glob("*/benchmarks")):
        dataset = bench_dir.parent.name
        for tsv in sorted(bench_dir.rglob("*.tsv")):
            rule = _rule_of(tsv.name, patterns)
            lines = tsv.read_text().splitlines()
            if rule is None or len(lines) < 2:
                continue
            values = dict(zip(lines[0].split("\t"), lines[1].split("\t")))
            rel = tsv.relative_to(bench_dir).with_suffix("")
            rss, wall = _artifact_attrs(bench_dir.parent / rel.with_suffix(".h5"))
            rows.append({
                "source": label, "dataset": dataset, "rule": rule, "job": str(rel),
                "s": float(values["s"]), "max_rss": float(values.get("max_rss", "nan").replace("NA", "nan")),
                "cpu_time": float(values.get("cpu_time", "nan").replace("NA", "nan")),
                "artifact_peak_rss_mb": rss, "artifact_wall_s": wall,
            })
    return rows


def write_snapshot(rows: list[dict], path: Path) -> None:
    cols = resources.MEASURED_COLUMNS
    lines = ["\t".join(cols)]
    for row in rows:
        lines.append("\t".join(f"{row[c]:.2f}" if isinstance(row[c], float) else str(row[c]) for c in cols))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", nargs="*", default=[], metavar="[LABEL=]DIR",
                        help="results folders of runs to measure (label: LABEL, else the folder's parent name)")
    parser.add_argument("--snapshot", action="store_true",
                        help="merge the runs given with --results into the snapshot file (same label replaces)")
    parser.add_argument("--measured", type=Path, default=resources.MEASURED_PATH, help="snapshot TSV")
    parser.add_argument("--table", type=Path, default=resources.TABLE_PATH, help="workflow/resources.yaml")
    parser.add_argument("--suggest", action="store_true", help="print requests derived from the measured peaks")
    args = parser.parse_args()

    patterns = benchmark_patterns()
    rows = resources.read_measured(args.measured) if args.measured.exists() else []
    if args.results:
        fresh = []
        for spec in args.results:
            label, _, folder = spec.rpartition("=")
            results = Path(folder)
            label = label or results.resolve().parent.name
            got = collect(results, patterns, label)
            print(f"{results}: {len(got)} jobs", file=sys.stderr)
            fresh += got
        labels = {r["source"] for r in fresh}
        rows = [r for r in rows if r["source"] not in labels] + fresh
        if args.snapshot:
            write_snapshot(rows, args.measured)
            print(f"wrote {args.measured} ({len(rows)} jobs)", file=sys.stderr)
            return
    table = resources.load_table(args.table)
    if args.suggest:
        print("# suggested from measured peaks (scripts/resources_table.py --suggest); threads as in the table")
        for rule, m in resources.summarise(rows).items():
            threads = {**table["default"], **table.get(rule, {})}["threads"]
            s = resources.suggest(m["rss_max"], m["s_max"])
            print(f"{rule}: {{threads: {threads}, mem_mb: {s['mem_mb']}, runtime: {s['runtime']}}}"
                  f"  # peak {m['rss_max']:.0f} MB, slowest {m['s_max']:.0f} s, {m['jobs']} jobs")
        return
    print(resources.markdown(rows, table), end="")


if __name__ == "__main__":
    main()
