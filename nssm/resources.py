"""Threads, memory and wall time of every Snakemake rule, from one table.

``workflow/resources.yaml`` holds one entry per rule (``threads``, ``mem_mb``, ``runtime`` in
minutes), derived from measured peaks by ``scripts/resources_table.py`` (docs/resources.md), plus
a ``default`` entry for a rule that has none yet. The config's ``resources`` section overrides
entries key by key, then a dataset's ``overrides.resources``; a Snakemake profile's
``set-threads`` / ``set-resources`` (or the same command-line flags) override all of these.
The workflow reads it through ``rule_threads`` / ``rule_resources`` in workflow/rules/common.smk.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

from nssm.errors import ConfigError

TABLE_PATH = Path(__file__).resolve().parents[1] / "workflow" / "resources.yaml"
KEYS = ("threads", "mem_mb", "runtime")

# How a measured peak becomes a request (scripts/resources_table.py --suggest, docs/resources.md)
MEM_HEADROOM, MEM_STEP_MB, MEM_MIN_MB = 1.5, 256, 512
TIME_HEADROOM, TIME_MIN_MINUTES = 3.0, 5


def _check_entry(where: str, entry, complete: bool) -> dict:
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected a mapping of {', '.join(KEYS)}, got {entry!r}")
    unknown = sorted(set(entry) - set(KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown} (allowed: {', '.join(KEYS)})")
    missing = [k for k in KEYS if k not in entry]
    if complete and missing:
        raise ConfigError(f"{where}: missing {missing}")
    for key, value in entry.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{where}.{key}: {value!r} is not a positive integer")
    return dict(entry)


@lru_cache(maxsize=4)
def load_table(path=TABLE_PATH) -> dict:
    """rule -> {threads, mem_mb, runtime}; every entry complete, ``default`` present."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"resource table not found at {path}")
    raw = yaml.safe_load(path.read_text()) or {}
    table = {rule: _check_entry(f"{path.name}: {rule}", entry, complete=True) for rule, entry in raw.items()}
    if "default" not in table:
        raise ConfigError(f"{path.name}: needs a 'default' entry for rules without their own")
    return table


def rule_resources(table: dict, config: dict, rule: str, dataset: str | None = None) -> dict:
    """Resolved {threads, mem_mb, runtime} of ``rule``: table entry (or default) < config < dataset overrides."""
    entry = dict(table["default"])
    entry.update(table.get(rule, {}))
    entry.update((config.get("resources") or {}).get(rule, {}))
    if dataset is not None:
        overrides = config.get("datasets", {}).get(dataset, {}).get("overrides", {})
        entry.update((overrides.get("resources") or {}).get(rule, {}))
    return entry


def suggest(peak_rss_mb: float, max_seconds: float) -> dict:
    """A request from measured peaks: memory x1.5 rounded up to 256 MB (>= 512), wall time x3 in minutes (>= 5)."""
    mem = max(MEM_MIN_MB, MEM_STEP_MB * math.ceil(MEM_HEADROOM * peak_rss_mb / MEM_STEP_MB))
    runtime = max(TIME_MIN_MINUTES, math.ceil(TIME_HEADROOM * max_seconds / 60.0))
    return {"mem_mb": int(mem), "runtime": int(runtime)}


# ----------------------------------------------------------------------------- the measured table

MEASURED_PATH = Path(__file__).resolve().parents[1] / "bench" / "results" / "resources_measured.tsv"
MEASURED_COLUMNS = ("source", "dataset", "rule", "job", "s", "max_rss", "cpu_time", "artifact_peak_rss_mb",
                    "artifact_wall_s")


def read_measured(path=MEASURED_PATH) -> list[dict]:
    """Rows of the measurement snapshot (one per job), numbers as floats (nan where unknown)."""
    lines = Path(path).read_text().splitlines()
    head = lines[0].split("\t")
    rows = []
    for line in lines[1:]:
        row = dict(zip(head, line.split("\t")))
        for key in MEASURED_COLUMNS[4:]:
            row[key] = float(row[key]) if row.get(key) not in (None, "", "nan") else math.nan
        rows.append(row)
    return rows


def summarise(rows: list[dict]) -> dict:
    """rule -> jobs, datasets, wall s (median, max), CPU s max, cores used max, peak RSS MB (max of both sources)."""
    import numpy as np

    out = {}
    for rule in sorted({r["rule"] for r in rows}):
        mine = [r for r in rows if r["rule"] == rule]
        s = np.array([r["s"] for r in mine])
        cpu = np.array([r["cpu_time"] for r in mine])
        rss = [v for r in mine for v in (r["max_rss"], r["artifact_peak_rss_mb"]) if not math.isnan(v)]
        cores = [c / w for c, w in zip(cpu, s) if w > 0 and not math.isnan(c)]
        out[rule] = {
            "jobs": len(mine),
            "datasets": sorted({r["dataset"] for r in mine}),
            "s_median": float(np.median(s)),
            "s_max": float(s.max()),
            "cpu_max": float(np.nanmax(cpu)) if np.isfinite(cpu).any() else math.nan,
            "cores_max": max(cores) if cores else math.nan,
            "rss_max": max(rss) if rss else math.nan,
        }
    return out


def markdown(rows: list[dict], table: dict) -> str:
    """docs/resources.md: measured peaks per rule beside what the workflow requests."""
    summary = summarise(rows)
    sources = sorted({r["source"] for r in rows})
    lines = [
        "# Resources per rule",
        "",
        "<!-- Generated by `python scripts/resources_table.py > docs/resources.md`; tests/test_resources.py checks it. -->",
        "",
        "What each rule asks for (`workflow/resources.yaml`: threads, memory `mem_mb`, wall time `runtime` in",
        "minutes) beside what its jobs were measured to use: Snakemake `benchmark:` TSVs (wall `s`, `max_rss`,",
        "`cpu_time`) and the peak RSS each stage records in its artifact (`peak_rss_mb`), the larger of the two.",
        f"{len(rows)} jobs from {len(sources)} runs ({', '.join(sources)}), snapshot in",
        "`bench/results/resources_measured.tsv` (`python scripts/resources_table.py --results DIR... --snapshot`",
        "adds runs). Snakemake samples `max_rss` and `cpu_time` (each second for 30 s, then every 30 s), so it can",
        "miss a job's last moments; `peak_rss_mb` is the stage process's exact peak (getrusage). Measured on 2",
        "cores shared with other jobs (load 2-9), so wall times vary 2-4x between runs of the same job.",
        "",
        f"Requests from peaks: memory = {MEM_HEADROOM}x the peak RSS rounded up to {MEM_STEP_MB} MB (at least",
        f"{MEM_MIN_MB}), wall time = {TIME_HEADROOM:g}x the slowest job, in minutes (at least {TIME_MIN_MINUTES});",
        "`--suggest` prints them. Memory and wall time grow with the attempt (x2 on the first retry, see",
        "`retries` in the SLURM profile), so a job killed for memory or time on a larger mesh is resubmitted",
        "with more; a stage that refused its input (exit 2) or is not implemented (exit 3) is not resubmitted",
        "(nssm/retry.py). Threads: what the stage can use (`cores used` = CPU s / wall s of the busiest job).",
        "",
        "| rule | jobs | datasets | wall s median | wall s max | CPU s max | cores used | peak RSS MB |"
        " threads | mem_mb | runtime min | mem headroom |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def fmt(x, digits=1):
        return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"

    rules = sorted(set(summary) | (set(table) - {"default"}))
    for rule in rules + ["default"]:
        entry = {**table["default"], **table.get(rule, {})}
        declared = f"{entry['threads']} | {entry['mem_mb']} | {entry['runtime']}"
        if rule not in table and rule != "default":
            declared += " (default)"
        m = summary.get(rule)
        if m is None:
            lines.append(f"| {rule} | 0 | not measured | - | - | - | - | - | {declared} | - |")
            continue
        headroom = entry["mem_mb"] / m["rss_max"] if m["rss_max"] and not math.isnan(m["rss_max"]) else math.nan
        lines.append(
            f"| {rule} | {m['jobs']} | {', '.join(m['datasets'])} | {fmt(m['s_median'])} | {fmt(m['s_max'])} |"
            f" {fmt(m['cpu_max'])} | {fmt(m['cores_max'], 2)} | {fmt(m['rss_max'], 0)} | {declared} |"
            f" {fmt(headroom, 2)}x |"
        )
    return "\n".join(lines) + "\n"
