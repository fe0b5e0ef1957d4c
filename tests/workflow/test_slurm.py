"""The toy pair through the SLURM profile, on a real (single-node) SLURM cluster.

Runs when SLURM answers on this machine (`sudo bash scripts/slurm_local.sh` sets one up; .ci/run
does so in CI) and the executor plugin is installed; skipped, saying which is missing, otherwise.
The profile groups the jobs: one SLURM job per shape and one per pair. The job completion log (what
`sacct -c` reads) must list each of them as COMPLETED with at least the CPUs, memory and time that
each of its rules asks for in workflow/resources.yaml.

The target is `layouts` (intake to cut-slim for the toy pair: 11 jobs in 3 SLURM jobs, about 2 minutes here),
so that CI can afford it; NSSM_SLURM_TARGET=demo runs the whole toy DAG (distill-map at 200 iterations).
"""

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from nssm import resources
from nssm.artifact import read_artifact

from conftest import REPO

# the smoke test's shorter distillation keeps the run to a few minutes; `make demo` runs the default
SHORT = "distill_map={iterations: 200, outlier_every: 100}"
TARGET = os.environ.get("NSSM_SLURM_TARGET", "layouts")
assert TARGET in ("layouts", "demo"), "NSSM_SLURM_TARGET is layouts or demo"
# options for the single-node test cluster (no slurmdbd, no accounts, quick first status check)
LOCAL_CLUSTER = ["--slurm-no-account", "--slurm-status-command", "squeue", "--slurm-init-seconds-before-status-checks",
                 "2", "--slurm-keep-successful-logs"]


def _slurm_up() -> str | None:
    """None when SLURM can run jobs here, else why not."""
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        return "snakemake-executor-plugin-slurm is not installed (make setup installs envs/requirements.txt)"
    if shutil.which("sinfo") is None or shutil.which("sbatch") is None:
        return "no SLURM client tools (sinfo, sbatch); set up a local cluster with: sudo bash scripts/slurm_local.sh"
    try:
        state = subprocess.run(["sinfo", "-h", "-o", "%t"], capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        return "sinfo does not answer (is slurmctld running? sudo bash scripts/slurm_local.sh)"
    if state.returncode != 0 or not re.search(r"^(idle|mix|alloc|comp)", state.stdout, re.M):
        found = (state.stdout + state.stderr).strip() or "sinfo printed nothing"
        return f"no SLURM node is up ({found}); start a local one with: sudo bash scripts/slurm_local.sh"
    return None


def _jobcomp_log() -> Path | None:
    out = subprocess.run(["scontrol", "show", "config"], capture_output=True, text=True, timeout=20).stdout
    loc = re.search(r"^JobCompLoc\s*=\s*(\S+)", out, re.M)
    kind = re.search(r"^JobCompType\s*=\s*(\S+)", out, re.M)
    if loc and kind and kind.group(1) == "jobcomp/filetxt":
        return Path(loc.group(1))
    return None


def _group_rules(names: tuple, table: dict) -> tuple:
    """``(group, rules)`` from a group job's log folder ``group_<group>_<rule>_<rule>...`` (rules in order)."""
    group, rest = names
    rules = []
    while rest:
        rule = max((r for r in table if rest == r or rest.startswith(r + "_")), key=len, default=None)
        assert rule is not None, f"unknown rule in the group job's name: {rest}"
        rules.append(rule)
        rest = rest[len(rule) + 1:]
    return group, tuple(rules)


@pytest.mark.slow
def test_toy_pair_runs_as_slurm_jobs(tmp_path):
    reason = _slurm_up()
    if reason:
        pytest.skip(reason)
    started = time.perf_counter()
    run = subprocess.run(
        [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--configfile", str(REPO / "config.yaml"),
         "--directory", str(tmp_path), "--profile", str(REPO / "workflow" / "profiles" / "slurm"), *LOCAL_CLUSTER,
         TARGET, "--config", SHORT],
        capture_output=True, text=True, timeout=1500,
    )
    wall = time.perf_counter() - started
    text = run.stdout + run.stderr
    assert run.returncode == 0, text[-4000:]
    pair = tmp_path / "results/toy/pairs/creature_A/creature_B"
    for side in "AB":
        assert read_artifact(pair / f"cut-slim-{side}.h5", "cut-slim").attrs["n_flipped"] == 0
    if TARGET == "demo":
        assert read_artifact(pair / "evaluate-nssm.h5", "evaluate").attrs["acc"] < 0.05

    # every job went through sbatch, one per shape and one per pair (the profile's groups); SLURM's logs are
    # kept per group job, in a folder named after the group and its rules
    submitted = dict(re.findall(r"Job \S+ has been submitted with SLURM jobid (\d+) \(log: (\S+)\)", text))
    table = resources.load_table()
    rules_of = {job: _group_rules(re.search(r"/group_(\w+?)_(\w+)/", log).groups(), table) for job, log in submitted.items()}
    expected = {"shape": ["intake", "render_views", "vit_features"], "pair": ["align", "cone_selection", "cut_slim", "lift_matches"]}
    if TARGET == "demo":  # the figures and ours evaluated too
        expected["pair"] = sorted(expected["pair"] + ["distill_map", "evaluate", "overfit", "pair_figures", "refine_map"])
    assert sorted(rules_of.values()) == sorted([("shape", tuple(expected["shape"]))] * 2 + [("pair", tuple(expected["pair"]))])
    for job, log in submitted.items():
        assert Path(log).is_file(), f"no SLURM log {log} for job {job}"

    # SLURM's own record of the jobs: state, and CPUs / memory / time limits that cover each of the group's rules
    jobcomp = _jobcomp_log()
    if jobcomp is not None:
        records = {}
        for line in jobcomp.read_text().splitlines():
            fields = dict(kv.split("=", 1) for kv in line.split() if "=" in kv)
            records[fields.get("JobId")] = fields
        for job, (group, rules) in rules_of.items():
            rec = records.get(job)
            assert rec is not None, f"SLURM job {job} ({group}) is not in {jobcomp}"
            assert rec["JobState"] == "COMPLETED", (group, rec["JobState"])
            entries = [{**table["default"], **table.get(rule, {})} for rule in rules]
            tres = dict(kv.split("=", 1) for kv in rec["Tres"].split(","))
            mem_mb = int(tres["mem"][:-1]) * (1024 if tres["mem"].endswith("G") else 1)
            assert int(tres["cpu"]) >= max(e["threads"] for e in entries), (group, tres)
            assert mem_mb >= max(e["mem_mb"] for e in entries), (group, tres)
            # the group's layers run one after another: its time limit adds theirs up (parallel jobs share one)
            assert int(rec["TimeLimit"]) >= max(e["runtime"] for e in entries) + len(entries) - 1, (group, rec["TimeLimit"])
        sacct = subprocess.run(["sacct", "-c", "-n", "-X", "--format=JobID,State", "-j", ",".join(rules_of)],
                               capture_output=True, text=True, timeout=60)
        if sacct.returncode == 0:
            assert sacct.stdout.count("COMPLETED") >= len(rules_of), sacct.stdout
    print(f"\ntoy pair, target {TARGET} ({SHORT}) through SLURM: {wall:.0f} s wall, {len(rules_of)} SLURM jobs")
