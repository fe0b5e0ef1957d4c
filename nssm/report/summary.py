"""The console summary a run ends with: per pair and method Acc / Bij / Inv, read from the
``evaluate-<method>.h5`` artifacts that exist (whatever methods they are), the map each evaluation
scored, the pair's colour-transfer figures and the HTML report.

Printed by the `demo` target and after a successful batch (`all`, `bench`, `report`, `maps`); by hand:
``python scripts/summary.py --results results --dataset toy``.
"""

from __future__ import annotations

import math
from pathlib import Path

# The figure files worth naming, in the order a user opens them (written by `snakemake figures`).
FIGURE_FILES = ("transfer.png", "transfer_A.ply", "transfer_B.ply", "uv_A.png", "uv_B.png", "cones_cut_A.png",
                "cones_cut_B.png")
# The exported map's files worth naming (written by `snakemake maps`, nssm/maps/export.py).
EXPORT_NAMES = ("map_A_to_B.txt", "map_A_to_B.vts", "map.npz", "README.txt")
# Above this many pairs a dataset is summarised by its means per method (the report has every row).
MAX_PAIR_ROWS = 10


def _method_order(method: str) -> tuple:
    return (not method.startswith("nssm"), method)


def pair_evaluations(pair_dir: Path) -> list[dict]:
    """One entry per ``evaluate-<method>.h5`` in ``pair_dir``: method, acc, bij, inv and map path, or an
    ``error`` (an unreadable artifact is reported, not skipped)."""
    from nssm.artifact import read_artifact
    from nssm.errors import NssmError

    rows = []
    paths = sorted(Path(pair_dir).glob("evaluate-*.h5"), key=lambda p: _method_order(p.stem.removeprefix("evaluate-")))
    for path in paths:
        method = path.stem.removeprefix("evaluate-")
        try:
            art = read_artifact(path, "evaluate", fields=[])
        except NssmError as exc:
            rows.append({"method": method, "error": str(exc).split(" -- ")[0]})
            continue
        row = {"method": method, **{k: float(art.attrs.get(k, math.nan)) for k in ("acc", "bij", "inv")}}
        row["map"] = art.inputs.get("map", {}).get("path", "")
        rows.append(row)
    return rows


def _num(x: float) -> str:
    return "    -" if x is None or math.isnan(x) else f"{x:.3f}"


def dataset_lines(results_dir, dataset: str, pairs) -> list[str]:
    """The summary lines of one dataset's pairs (``pairs``: (src, tgt) tuples)."""
    from nssm.report.html import pair_failure

    base = Path(results_dir) / dataset
    lines = [f"{dataset}: {len(pairs)} pair{'s' if len(pairs) != 1 else ''} in {base}"]
    per_method: dict[str, list[dict]] = {}
    missing = []
    detail = len(pairs) <= MAX_PAIR_ROWS
    for src, tgt in pairs:
        pair_dir = base / "pairs" / src / tgt
        rows = pair_evaluations(pair_dir)
        for row in rows:
            per_method.setdefault(row["method"], []).append(row)
        if not rows:
            missing.append((src, tgt))
        if not detail:
            continue
        lines.append(f"  {src} -> {tgt}")
        export = pair_dir / "export"
        exported = (export / "map.npz").is_file()
        if exported:  # `snakemake maps`: the final map in the input files' numbering
            lines.append(f"    map in the input files' numbering: {export}/ {', '.join(EXPORT_NAMES)}")
        if not rows:
            if not exported:
                lines.append(f"    no evaluation: {pair_failure(base, src, tgt, 'nssm')}")
            continue
        width = max(6, *(len(r["method"]) for r in rows))
        lines.append(f"    {'method':<{width}}    Acc    Bij    Inv  map")
        for row in rows:
            if "error" in row:
                lines.append(f"    {row['method']:<{width}}  unreadable: {row['error']}")
            else:
                lines.append(f"    {row['method']:<{width}}  {_num(row['acc'])}  {_num(row['bij'])}  {_num(row['inv'])}"
                             f"  {row['map']}")
        figures = [name for name in FIGURE_FILES if (pair_dir / "figures" / name).is_file()]
        if figures:
            lines.append(f"    figures: {pair_dir / 'figures'}/ {', '.join(figures)}")
    if not detail:
        width = max([6] + [len(m) for m in per_method])
        lines.append(f"  {'method':<{width}}  pairs  mean Acc  mean Bij  mean Inv")
        for method, rows in per_method.items():
            good = [r for r in rows if "error" not in r]
            means = [sum(r[k] for r in good) / len(good) if good else math.nan for k in ("acc", "bij", "inv")]
            lines.append(f"  {method:<{width}}  {len(good):5d}  " + "  ".join(f"{_num(m):>8}" for m in means))
        lines.append(f"  maps and figures: {base / 'pairs'}/<src>/<tgt>/")
        if missing:
            lines.append(f"  {len(missing)} pair(s) without an evaluation, first: {missing[0][0]} -> {missing[0][1]}")
    return lines


def summary_text(results_dir, datasets: dict, report=None) -> str:
    """``datasets``: name -> list of (src, tgt) pairs. ``report``: the HTML page, named when it exists."""
    lines = ["", "=== nssm summary ==="]
    for name, pairs in datasets.items():
        lines += dataset_lines(results_dir, name, pairs)
    if report is not None and Path(report).is_file():
        lines.append(f"report: {report}")
    lines.append("Acc: mean geodesic error / sqrt(area) (lower is better); Bij: A->B->A round trip; "
                 "Inv: fraction of flipped triangles.")
    return "\n".join(lines) + "\n"


def config_pairs(config: dict, repo, names=None) -> dict:
    """name -> pairs of the datasets ``names`` (default: those `run` names), as the workflow reads them."""
    from nssm.config import run_datasets
    from nssm.data.datasets import read_pairs

    result = {}
    for name in names if names is not None else run_datasets(config):
        entry = config["datasets"][name]
        path = Path(entry["pairs"])
        result[name] = read_pairs(path if path.is_absolute() else Path(repo) / path, entry.get("limit", 0))
    return result
