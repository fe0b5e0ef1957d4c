"""Check that a refactoring changed no result: run the same workflow twice and compare every artifact.

    python scripts/check_identical.py run --results /tmp/before/results    # at the old commit
    python scripts/check_identical.py run --results /tmp/after/results     # at the new commit
    python scripts/check_identical.py compare /tmp/before/results /tmp/after/results [--repos OLD_CHECKOUT NEW_CHECKOUT]

``run`` computes the toy pair (every method, baselines, evaluate, figures, export) with the defaults,
and the first two FAUST dev pairs (every method and baseline, evaluate) with fewer training iterations
(the same code paths, a few minutes instead of a quarter of an hour). ``compare`` reads every ``*.h5``
artifact (and the exported ``.txt``/``.vts`` maps) under both trees and requires each dataset to be equal
bit for bit (same dtype, shape and bytes) and every attribute to be equal, except those that record
when, where, how fast or by which code version a file was made (:data:`VOLATILE_ATTRS`). Input files
inside the results folder are compared by role and relative path (their bytes hold those volatile
attributes, so their sha256 differs on every run; their contents are compared as files of their own),
input files outside it by path and sha256; ``--repos`` names the two checkouts, so that paths into them
(the toy meshes) compare equal. Exit code 0 when everything matches.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

# Attributes that differ between two runs of the same code on the same inputs, or between code
# versions whose results are the same.
VOLATILE_ATTRS = {
    "code_fingerprint", "created_utc", "argv_json", "hostname", "wall_seconds", "peak_rss_mb",
    "train_seconds", "zoomout_seconds", "seconds_ab", "seconds_ba", "nssm_version",
}


def _without_timings(value):
    """A JSON attribute's value without its timings (keys ending in ``seconds``: SLIM's, Tutte's)."""
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if not k.endswith("seconds")}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value

# The FAUST pairs train for fewer iterations: the check is about code paths, not about accuracy.
FAUST_OVERLAY = {
    "datasets": {"faust_r": {"limit": 2}},
    "overfit": {"iterations": 300},
    "distill_map": {"iterations": 300},
    "refine_map": {"iterations": 100},
}


def run(results: Path) -> None:
    import yaml

    results = results.resolve()
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as fh:
        yaml.safe_dump(FAUST_OVERLAY, fh)
        overlay = fh.name
    snake = [sys.executable, "-m", "snakemake", "--cores", "2", "--keep-going"]
    steps = [
        snake + ["--config", f"results={results}", "run=toy", "--", "all", "figures"],
        snake + ["--configfile", str(REPO / "config.yaml"), overlay, "--config", f"results={results}",
                 "run=faust_r", "--", "all"],
    ]
    for cmd in steps:
        print("+", " ".join(cmd), flush=True)
        subprocess.run(cmd, cwd=REPO, check=True)


def _attrs(h5, root: Path, repo: str | None) -> dict:
    out = {}
    for key in h5.attrs:
        if key in VOLATILE_ATTRS:
            continue
        value = h5.attrs[key]
        if isinstance(value, bytes):
            value = value.decode()
        if isinstance(value, str) and repo:
            value = value.replace(repo.rstrip("/") + "/", "<repo>/")
        if key == "inputs_json":
            roles = json.loads(value)
            for entry in roles.values():
                path = Path(entry["path"])
                if not path.is_absolute() and repo:  # a run with a relative results folder, from its checkout
                    path = Path(repo) / path
                try:
                    entry["path"] = "<results>/" + str(path.resolve().relative_to(root))
                    del entry["sha256"]
                except ValueError:
                    pass  # a dataset file outside the results folder: same path and bytes in both runs
            value = json.dumps(roles, sort_keys=True)
        elif key.endswith("_json"):
            value = json.dumps(_without_timings(json.loads(value)), sort_keys=True)
        elif isinstance(value, (float, np.floating)) and np.isnan(value):
            value = "nan"  # NaN equals NaN here
        out[key] = value.tobytes() if isinstance(value, np.ndarray) else value
    return out


def _datasets(h5) -> dict:
    import h5py

    found = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            data = obj[()]
            found[name] = (str(obj.dtype), np.shape(data), np.asarray(data).tobytes())

    h5.visititems(visit)
    return found


def compare_file(a: Path, b: Path, root_a: Path, root_b: Path, repos=(None, None)) -> list[str]:
    import h5py

    problems = []
    with h5py.File(a, "r") as ha, h5py.File(b, "r") as hb:
        da, db = _datasets(ha), _datasets(hb)
        for name in sorted(set(da) | set(db)):
            if name not in da or name not in db:
                problems.append(f"dataset {name} only in {'after' if name in db else 'before'}")
            elif da[name][:2] != db[name][:2]:
                problems.append(f"dataset {name}: dtype/shape {da[name][:2]} vs {db[name][:2]}")
            elif da[name][2] != db[name][2]:
                x = np.frombuffer(da[name][2], dtype=np.uint8)
                y = np.frombuffer(db[name][2], dtype=np.uint8)
                problems.append(f"dataset {name}: {int(np.count_nonzero(x != y))} bytes differ")
        aa, ab = _attrs(ha, root_a, repos[0]), _attrs(hb, root_b, repos[1])
        for key in sorted(set(aa) | set(ab)):
            if aa.get(key) != ab.get(key):
                problems.append(f"attribute {key}: {str(aa.get(key))[:120]!r} vs {str(ab.get(key))[:120]!r}")
    return problems


def compare(before: Path, after: Path, repos=(None, None)) -> int:
    before, after = before.resolve(), after.resolve()
    patterns = ("*.h5", "*.txt", "*.vts")
    files_a = {p.relative_to(before) for pat in patterns for p in before.rglob(pat) if "logs" not in p.parts}
    files_b = {p.relative_to(after) for pat in patterns for p in after.rglob(pat) if "logs" not in p.parts}
    missing = sorted(files_a ^ files_b)
    for rel in missing:
        print(f"MISSING {rel} only in {'before' if rel in files_a else 'after'}")
    differing = 0
    for rel in sorted(files_a & files_b):
        if rel.suffix == ".h5":
            problems = compare_file(before / rel, after / rel, before, after, repos)
        else:
            problems = [] if (before / rel).read_bytes() == (after / rel).read_bytes() else ["contents differ"]
        if problems:
            differing += 1
            print(f"DIFFERS {rel}")
            for p in problems:
                print(f"    {p}")
    common = len(files_a & files_b)
    print(f"{common - differing} of {common} files in both trees identical; {len(missing)} in one tree only")
    return 1 if differing or missing else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="compute the toy pair and two FAUST pairs into RESULTS")
    p_run.add_argument("--results", type=Path, required=True)
    p_cmp = sub.add_parser("compare", help="compare two results trees")
    p_cmp.add_argument("before", type=Path)
    p_cmp.add_argument("after", type=Path)
    p_cmp.add_argument("--repos", nargs=2, metavar=("BEFORE_REPO", "AFTER_REPO"), default=(None, None),
                       help="the checkouts the two runs were made in (their paths are then compared as equal)")
    args = parser.parse_args()
    if args.command == "run":
        run(args.results)
    else:
        sys.exit(compare(args.before, args.after, tuple(str(Path(r).resolve()) if r else None for r in args.repos)))


if __name__ == "__main__":
    main()
