"""Tables of a batch: per-pair and mean Acc / Bij / Inv of ours and the baselines, with seconds per stage.

Reads the evaluate artifacts and Snakemake's per-job benchmark TSVs; writes markdown.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from nssm.catalog import OPTIONAL_PAIR_STEPS, PAIR_STEPS, SHAPE_STEPS


def benchmark_seconds(tsv: Path) -> float:
    """Wall seconds from a Snakemake benchmark TSV (first column of the data row)."""
    try:
        lines = tsv.read_text().splitlines()
        return float(lines[1].split("\t")[0])
    except (OSError, IndexError, ValueError):
        return math.nan


def collect(results_dir, dataset: str, pairs, methods, stored: dict | None = None) -> list[dict]:
    """One row per pair: each method's Acc / Acc_sym / Bij / Inv (or its error) and the seconds of ours.

    ``stored`` maps a method to ``f(src, tgt) -> {"acc", "acc_sym", "bij", "inv", ...}`` for baselines
    read from results stored with the dataset instead of an evaluate artifact (SHREC'07's BIM errors);
    an :class:`NssmError` it raises becomes the row's error.
    """
    from nssm.artifact import read_artifact
    from nssm.errors import ArtifactError, NssmError

    stored = stored or {}
    base = Path(results_dir) / dataset
    rows = []
    for src, tgt in pairs:
        row = {"pair": f"{src} -> {tgt}"}
        for method in methods:
            if method in stored:
                try:
                    row[method] = stored[method](src, tgt)
                except NssmError as exc:
                    row[method] = {"error": str(exc)}
                continue
            path = base / "pairs" / src / tgt / f"evaluate-{method}.h5"
            try:
                art = read_artifact(path, "evaluate", fields=["errors"])
                row[method] = {k: art.attrs[k] for k in ("acc", "acc_sym", "bij", "inv")}
            except ArtifactError as exc:
                row[method] = {"error": str(exc).split(" -- ")[0]}
        bench = base / "benchmarks"
        row["seconds_pair"] = sum(benchmark_seconds(bench / "pairs" / src / tgt / f"{s}.tsv") for s in PAIR_STEPS) + sum(
            t for t in (benchmark_seconds(bench / "pairs" / src / tgt / f"{s}.tsv") for s in OPTIONAL_PAIR_STEPS)
            if not math.isnan(t))
        row["seconds_shapes"] = sum(benchmark_seconds(bench / "shapes" / s / f"{st}.tsv") for s in (src, tgt) for st in SHAPE_STEPS)
        rows.append(row)
    return rows


def stored_readers(adapter_name: str, root, methods) -> dict:
    """The ``stored`` argument of :func:`collect` for a dataset: BIM's stored SHREC'07 errors, if listed."""
    from nssm.baselines.bim import bim_result_path, stored_bim_errors, stored_result_baselines

    readers = {}
    if "bim" in stored_result_baselines(adapter_name, methods):
        def bim(src, tgt):
            result = stored_bim_errors(bim_result_path(adapter_name, root, src, tgt))
            return {"acc": result["acc"], "acc_sym": math.nan, "bij": math.nan, "inv": math.nan,
                    "acc_flip": result["acc_flip"], "errors": result["errors"], "errors_flip": result["errors_flip"],
                    "stored": True}

        readers["bim"] = bim
    return readers


def _fmt(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"


def markdown_table(rows: list[dict], methods) -> str:
    head = "| pair | " + " | ".join(f"{m} Acc | {m} Acc_sym | {m} Bij | {m} Inv" for m in methods) + " | s/pair (ours) |"
    sep = "|---|" + "---|" * (4 * len(methods)) + "---|"
    lines = [head, sep]
    for row in rows:
        cells = []
        for m in methods:
            r = row[m]
            cells += ["failed"] * 4 if "error" in r else [_fmt(r["acc"]), _fmt(r["acc_sym"]), _fmt(r["bij"]), _fmt(r["inv"])]
        lines.append(f"| {row['pair']} | " + " | ".join(cells) + f" | {_fmt(row['seconds_pair'] + row['seconds_shapes'])} |")
    means = []
    for m in methods:
        ok = [r[m] for r in rows if "error" not in r[m]]
        for key in ("acc", "acc_sym", "bij", "inv"):
            vals = [v[key] for v in ok if not math.isnan(v[key])]
            means.append(_fmt(float(np.mean(vals))) if vals else "-")
    ok_pairs = {m: sum("error" not in r[m] for r in rows) for m in methods}
    lines.append(f"| **mean** ({', '.join(f'{m}: {n}/{len(rows)} pairs' for m, n in ok_pairs.items())}) | "
                 + " | ".join(means) + " | |")
    failures = [f"- {row['pair']} ({m}): {row[m]['error']}" for row in rows for m in methods if "error" in row[m]]
    if failures:
        lines += ["", "Failed pairs:", *failures]
    return "\n".join(lines) + "\n"
