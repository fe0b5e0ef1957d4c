"""One dev-list table from two recorded quality tables, where a change touched only some rows.

A change that alters the maps of a few pairs only (``intake.upright`` turned three of TOSCA's 24 shapes)
does not need the whole list rerun: the other pairs' artifacts would be the same bit for bit. This reads the
per-pair sections of an earlier ``bench_quality.py`` table (``--base``) and of one computed after the change
on the touched rows and perhaps more (``--new``), takes each row from ``--new`` where it has it and from
``--base`` otherwise, and
prints the halves' Acc (mean, median), Acc_sym and swaps per method present in both. Bij, Inv and flips are
not in the per-pair sections, so they are not merged: read them in the two tables.

    python bench/merge_quality_tables.py --base bench/results/quality_tosca_noniso.md \
        --new bench/results/quality_tosca_noniso_upright.md --out bench/results/quality_tosca_noniso_merged.md

Say why the rows kept from ``--base`` are unchanged (``--why``): it is recorded with the table. The merged
rows are written in the per-pair format too, so a merged table can be the ``--base`` of a later merge.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from benchlib import command_line, commit, publish

CELL = re.compile(r"^([0-9.]+) \(([0-9.]+|-)\)$")  # "-": no symmetric ground truth (SHREC'19)


def per_pair(path: Path) -> tuple[list[str], dict[int, dict]]:
    """The methods of a table's per-pair section and its rows: ``row -> {half, pair, method: (acc, acc_sym)}``
    (a method that failed on a row is left out of it)."""
    lines = Path(path).read_text().splitlines()
    try:
        start = lines.index("## per pair")
    except ValueError:
        raise SystemExit(f"{path}: no '## per pair' section (not a bench_quality.py table)") from None
    header = [c.strip() for c in lines[start + 2].strip("|").split("|")]
    methods = [h.removesuffix(" Acc (sym)") for h in header[3:]]
    rows = {}
    for line in lines[start + 4:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        entry = {"half": cells[1], "pair": cells[2]}
        for m, cell in zip(methods, cells[3:]):
            got = CELL.match(cell)
            if got:
                entry[m] = (float(got[1]), float("nan") if got[2] == "-" else float(got[2]))
        rows[int(cells[0])] = entry
    return methods, rows


def summary(rows: dict[int, dict], methods: list[str]) -> list[str]:
    lines = ["| method | pairs | Acc mean | Acc median | Acc_sym mean | swaps |", "|---|---|---|---|---|---|"]
    for m in methods:
        got = np.array([r[m] for r in rows.values() if m in r]).reshape(-1, 2)
        if not len(got):
            lines.append(f"| {m} | 0/{len(rows)} | | | | |")
            continue
        acc, sym = got[:, 0], got[:, 1]
        if np.isnan(sym).all():  # no symmetric ground truth: no Acc_sym, no swap count
            lines.append(f"| {m} | {len(got)}/{len(rows)} | {acc.mean():.3f} | {np.median(acc):.3f} | - | - |")
            continue
        lines.append(f"| {m} | {len(got)}/{len(rows)} | {acc.mean():.3f} | {np.median(acc):.3f} | {np.nanmean(sym):.3f} "
                     f"| {int(np.sum(acc > 2 * sym))} |")
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--base", type=Path, required=True, help="the earlier table (all rows)")
    parser.add_argument("--new", type=Path, required=True, help="the table of the rows rerun after the change")
    parser.add_argument("--why", required=True, help="why the rows taken from --base are unchanged (recorded)")
    parser.add_argument("--base-rows-only", action="store_true",
                        help="keep --base's rows only: replace those --new has, add none")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()

    base_methods, base = per_pair(args.base)
    new_methods, new = per_pair(args.new)
    methods = [m for m in base_methods if m in new_methods]
    replaced = sorted(set(base) & set(new))
    added = [] if args.base_rows_only else sorted(set(new) - set(base))
    merged = {row: new.get(row) or base[row] for row in sorted(set(base) | set(added))}
    for row in replaced:
        if base[row]["pair"] != new[row]["pair"]:
            raise SystemExit(f"row {row} is {base[row]['pair']} in {args.base} but {new[row]['pair']} in {args.new}: "
                             "not the same pair list")
    lines = [f"# Merged quality table: {args.base.name} with rows {', '.join(map(str, replaced))} replaced and "
             f"{', '.join(map(str, added)) or 'none'} added from {args.new.name}",
             "", f"`{command_line()}` at commit {commit()}.", "",
             f"Rows kept from {args.base.name}: {args.why}", "",
             "Only Acc (direct and symmetric) is merged: Bij, Inv and flips are in the two tables. A swap is a pair "
             "with Acc > 2 x Acc_sym.", ""]
    for half in ("tune", "report"):
        lines += [f"## {half} half", "", *summary({k: v for k, v in merged.items() if v["half"] == half}, methods), ""]
    lines += ["## all rows", "", *summary(merged, methods), "", "## rows replaced (the others of the new table are added)", "",
              "| row | half | pair | " + " | ".join(f"{m} before -> after" for m in methods) + " |",
              "|---|---|---|" + "---|" * len(methods)]
    for row in replaced:
        cells = [f"{base[row][m][0]:.3f} -> {new[row][m][0]:.3f}" if m in base[row] and m in new[row] else "-"
                 for m in methods]
        lines.append(f"| {row} | {new[row]['half']} | {new[row]['pair']} | " + " | ".join(cells) + " |")
    # the merged rows in bench_quality.py's per-pair format, so that a merged table can be the --base of the next
    lines += ["", "## per pair", "", "| row | half | pair | " + " | ".join(f"{m} Acc (sym)" for m in methods) + " |",
              "|---|---|---|" + "---|" * len(methods)]
    for row, entry in merged.items():
        cells = [f"{entry[m][0]:.3f} ({'-' if np.isnan(entry[m][1]) else format(entry[m][1], '.3f')})" if m in entry
                 else "-" for m in methods]
        lines.append(f"| {row} | {entry['half']} | {entry['pair']} | " + " | ".join(cells) + " |")
    publish(lines, args.out)


if __name__ == "__main__":
    main()
