"""The toy pair through the SLURM profile, on a real (single-node) SLURM cluster.

Runs when SLURM answers on this machine (`sudo bash scripts/slurm_local.sh` sets one up; .ci/run
does so in CI) and the executor plugin is installed; skipped, saying which is missing, otherwise.
Every job of the toy DAG becomes a SLURM job; the job completion log (what `sacct -c` reads) must
list each of them as COMPLETED with the CPUs and memory its rule asks for in workflow/resources.yaml.

The target is `layouts` (intake to cut-slim for the toy pair: 11 SLURM jobs, about 6 minutes here),
so that CI can afford it; NSSM_SLURM_TARGET=demo runs the whole toy DAG (13 jobs, distill-map at
200 iterations; 15 minutes on this loaded 2-core machine).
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

    # every job went through sbatch; SLURM's logs are kept per rule, named by SLURM job id
    submitted = dict(re.findall(r"Job \d+ has been submitted with SLURM jobid (\d+) \(log: (\S+)\)", text))
    rule_of = {job: re.search(r"/rule_(\w+)/", log).group(1) for job, log in submitted.items()}
    expected = {"intake": 2, "render_views": 2, "vit_features": 2, "align": 1, "lift_matches": 1, "cone_selection": 1,
                "cut_slim": 2}
    if TARGET == "demo":
        expected.update(overfit=1, distill_map=1, evaluate=1, pair_figures=1)  # demo: the figures too
    assert sorted(rule_of.values()) == sorted(r for r, n in expected.items() for _ in range(n))
    for job, log in submitted.items():
        assert Path(log).is_file(), f"no SLURM log {log} for job {job}"

    # SLURM's own record of the jobs: state and the CPUs / memory / time limit they ran with
    jobcomp = _jobcomp_log()
    if jobcomp is not None:
        records = {}
        for line in jobcomp.read_text().splitlines():
            fields = dict(kv.split("=", 1) for kv in line.split() if "=" in kv)
            records[fields.get("JobId")] = fields
        table = resources.load_table()
        for job, rule in rule_of.items():
            rec = records.get(job)
            assert rec is not None, f"SLURM job {job} ({rule}) is not in {jobcomp}"
            assert rec["JobState"] == "COMPLETED", (rule, rec["JobState"])
            entry = {**table["default"], **table.get(rule, {})}
            tres = dict(kv.split("=", 1) for kv in rec["Tres"].split(","))
            assert tres["cpu"] == str(entry["threads"]), (rule, tres)
            assert tres["mem"] == f"{entry['mem_mb']}M", (rule, tres)
            assert rec["TimeLimit"] == str(entry["runtime"]), (rule, rec["TimeLimit"])
        sacct = subprocess.run(["sacct", "-c", "-n", "-X", "--format=JobID,State", "-j", ",".join(rule_of)],
                               capture_output=True, text=True, timeout=60)
        if sacct.returncode == 0:
            assert sacct.stdout.count("COMPLETED") >= len(rule_of), sacct.stdout
    print(f"\ntoy pair, target {TARGET} ({SHORT}) through SLURM: {wall:.0f} s wall, {len(rule_of)} SLURM jobs")
