"""What every benchmark script here shares: the command line it records and how it publishes its table.

The scripts run as ``python bench/<name>.py``, which puts this folder on ``sys.path``.
"""

import math
import shlex
import sys
from pathlib import Path


def command_line() -> str:
    """The command that produced a table, as a user would retype it."""
    return "python " + " ".join(shlex.quote(a) for a in sys.argv)


def benchmark_file(path: Path) -> tuple[float, float]:
    """(seconds, max_rss MB) of a Snakemake ``benchmark:`` file; NaNs where the job did not run."""
    try:
        header, row = Path(path).read_text().splitlines()[:2]
    except (OSError, ValueError):
        return math.nan, math.nan
    cells = dict(zip(header.split("\t"), row.split("\t")))
    try:
        return float(cells["s"]), float(cells["max_rss"])
    except (KeyError, ValueError):
        return math.nan, math.nan


def publish(lines: list[str], out: Path | None) -> str:
    """Print the markdown report and, with ``out``, record it there (parents created)."""
    text = "\n".join(lines).rstrip("\n") + "\n"
    print(text)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    return text


REPO = Path(__file__).resolve().parents[1]


def parse_rows(text: str) -> list[int]:
    """0-based rows of a pair list: ``"0-7"``, ``"0,1,46,47"`` or both mixed; sorted, each once."""
    rows = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        rows += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return sorted(set(rows))


def dev_rows(dataset: str, rows: str):
    """The validated config, the dataset's entry with its root and pair list resolved against the
    repository, and the chosen rows as ``(row, half, src, tgt)``: half ``tune`` for even rows (where
    parameters are chosen), ``report`` for odd ones (held out)."""
    import yaml

    from nssm.config import validate_config
    from nssm.data.datasets import read_pairs

    cfg = validate_config(yaml.safe_load((REPO / "config.yaml").read_text()))
    entry = dict(cfg["datasets"][dataset])
    for key in ("root", "pairs"):
        entry[key] = Path(entry[key]) if Path(entry[key]).is_absolute() else REPO / entry[key]
    all_pairs = read_pairs(entry["pairs"], 0)
    chosen = [(i, "tune" if i % 2 == 0 else "report", *all_pairs[i]) for i in parse_rows(rows)]
    return cfg, entry, chosen


def pair_layouts_and_matches(pair: Path):
    """A finished pair folder's cut-slim layouts (:class:`nssm.maps.distill.CutSide` of A and B) and its fuzzy
    matches (the dict distill takes), for the benchmarks that time the training loops on a real pair."""
    from nssm.artifact import read_artifact
    from nssm.maps.distill import read_cut_side

    cut_a, _ = read_cut_side(pair / "cut-slim-A.h5")
    cut_b, _ = read_cut_side(pair / "cut-slim-B.h5")
    keys = ("src_face", "src_bary", "tgt_face", "tgt_bary")
    m = read_artifact(pair / "lift-matches.h5", "lift-matches", fields=list(keys))
    return cut_a, cut_b, {k: m[k] for k in keys}


def commit() -> str:
    """The short commit the table is made at."""
    import subprocess

    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
