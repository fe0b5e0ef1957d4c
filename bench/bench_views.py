#!/usr/bin/env python
"""Per-stage timings of the views pipeline for one FAUST pair with the default config.

Runs the stage functions (intake, render-views, vit-features with the embedded backend, align,
lift-matches) on artifacts in a temporary directory, for two 5k-vertex FAUST shapes and the pair
between them, and prints a markdown table: seconds per stage (artifact write included), peak RSS
after each stage (``resource.getrusage``, a running maximum of this process) and artifact sizes,
against the targets: 200 views + embedded features <= 60 s per shape, lift-matches <= 20 s per pair.
Writes the table (with the command line) to ``--out``.

    python bench/bench_views.py [--a tr_reg_000] [--b tr_reg_001] [--resolution 448] [--n-roll 10]
"""

import argparse
import logging
import resource
import sys
import tempfile
import time
from pathlib import Path


from benchlib import command_line, publish

from nssm.cli import Context
from nssm.config import section_defaults
from nssm.stages import align as align_stage, intake, lift_matches, render_views, vit_features

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "faust_r" / "vtx_5k"
RESULTS = Path(__file__).resolve().parent / "results"


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", default="tr_reg_000")
    ap.add_argument("--b", default="tr_reg_001")
    ap.add_argument("--resolution", type=int, default=None, help="default: the config's (448)")
    ap.add_argument("--n-roll", type=int, default=None, help="default: the config's (10)")
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--out", type=Path, default=RESULTS / "views.md")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)

    rp = section_defaults("render_views")
    if args.resolution:
        rp["resolution"] = args.resolution
    if args.n_roll:
        rp["n_roll"] = args.n_roll
    fp = {**section_defaults("vit_features"), "backend": "embedded"}
    n_views = rp["n_yaw"] * (rp["n_roll"] + len(rp["elevations_deg"]))
    rows = []  # (what, stage, seconds, peak RSS, artifact bytes, target)

    def timed(what, stage, fn, out, target=""):
        t = time.perf_counter()
        fn()
        dt = time.perf_counter() - t
        rows.append((what, stage, dt, peak_rss_mib(), Path(out).stat().st_size, target))
        print(f"  {what} {stage}: {dt:.1f} s", file=sys.stderr, flush=True)
        return dt

    t_start = time.perf_counter()
    per_shape = {}
    with tempfile.TemporaryDirectory(prefix="nssm-bench-views-") as tmp:
        tmp = Path(tmp)
        for name in (args.a, args.b):
            d = tmp / name
            d.mkdir()
            timed(name, "intake", lambda: intake.run({"mesh": args.data / f"{name}.off"}, d / "intake.h5",
                                                     section_defaults("intake"), Context()), d / "intake.h5")
            t1 = timed(name, f"render-views ({n_views} views, {rp['resolution']} px)",
                       lambda: render_views.run({"intake": d / "intake.h5"}, d / "views.h5", rp, Context()), d / "views.h5")
            t2 = timed(name, "vit-features (embedded)",
                       lambda: vit_features.run({"views": d / "views.h5", "intake": d / "intake.h5"}, d / "features.h5", fp,
                                                Context()),
                       d / "features.h5")
            per_shape[name] = t1 + t2
            rows.append((name, "render-views + features", t1 + t2, peak_rss_mib(), 0, "<= 60 s"))
        a, b = tmp / args.a, tmp / args.b
        p = tmp / "pair"
        p.mkdir()
        timed("pair", "align", lambda: align_stage.run({"features_a": a / "features.h5", "features_b": b / "features.h5"},
                                                 p / "align.h5", section_defaults("align"), Context()), p / "align.h5")
        timed("pair", "lift-matches",
                       lambda: lift_matches.run({"views_a": a / "views.h5", "views_b": b / "views.h5",
                                                  "features_a": a / "features.h5", "features_b": b / "features.h5",
                                                  "intake_a": a / "intake.h5", "intake_b": b / "intake.h5",
                                                  "align": p / "align.h5"},
                                                 p / "lift-matches.h5", section_defaults("lift_matches"),
                                                 Context(options={"saliency_threshold": fp["saliency_threshold"]})),
                       p / "lift-matches.h5", "<= 20 s")
        from nssm.artifact import read_artifact

        align = read_artifact(p / "align.h5", "align")
        lift = read_artifact(p / "lift-matches.h5", "lift-matches")
        shift, n_matches = int(align.attrs["shift"]), len(lift["src_face"])

    lines = ["# Views pipeline per-stage benchmark (embedded backend)", "", "```",
             command_line(), "```", "",
             f"Shapes {args.a}, {args.b} (FAUST 5k vertices); render_views {rp['n_yaw']} yaws x {rp['n_roll']} "
             f"rolls = {n_views} views at {rp['resolution']} px, shadows {rp['shadows']}; features: embedded "
             f"backend, patch {fp['patch_size']}. Stage functions on artifacts in a temp dir (times include "
             f"reading inputs and writing the artifact). Peak RSS is the running maximum of this one process. "
             f"2 CPU cores shared with another benchmark.", "",
             "| shape / pair | stage | seconds | peak RSS (MiB) | artifact (MiB) | target | meets |",
             "|---|---|---|---|---|---|---|"]
    for what, stage, dt, rss, size, target in rows:
        meets = ""
        if target:
            meets = "yes" if dt <= float(target.split()[1]) else "no"
        size_s = f"{size / 2**20:.2f}" if size else ""
        lines.append(f"| {what} | {stage} | {dt:.1f} | {rss:.0f} | {size_s} | {target} | {meets} |")
    lines += ["", f"Pair {args.a} -> {args.b}: shift {shift}, {n_matches} fuzzy matches "
              f"({n_matches / n_views:.0f} per view). Total wall time {time.perf_counter() - t_start:.0f} s."]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
