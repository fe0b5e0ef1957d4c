"""Resources per rule: one measured table, overridable from the config and from a profile, and
threads that reach the numeric libraries."""

import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from nssm import resources
from nssm.config import validate_config
from nssm.errors import ConfigError

from conftest import REPO

sys.path.insert(0, str(REPO / "scripts"))
import resources_table  # noqa: E402

RULES_DIR = REPO / "workflow" / "rules"


def rule_blocks():
    """rule name -> its text, for every rule in workflow/rules/*.smk."""
    blocks = {}
    for smk in sorted(RULES_DIR.glob("*.smk")):
        for block in re.split(r"(?m)^(?=rule \w+:)", smk.read_text()):
            name = re.match(r"rule (\w+):", block)
            if name:
                blocks[name.group(1)] = block
    return blocks


def test_every_job_rule_takes_its_resources_from_the_table():
    table = resources.load_table()
    # rules that run a stage (shell:); `run:` rules such as bench and report are localrules
    jobs = {name: block for name, block in rule_blocks().items() if re.search(r"(?m)^    shell:", block)}
    assert len(jobs) >= 12
    for name, block in jobs.items():
        assert f'threads: threads_of("{name}")' in block, f"rule {name}: use threads_of({name!r})"
        assert f'**resources_of("{name}")' in block, f"rule {name}: use resources: **resources_of({name!r})"
        assert name in table, f"rule {name} has no entry in workflow/resources.yaml (measure: scripts/resources_table.py)"
    assert set(table) - {"default"} <= set(jobs), "workflow/resources.yaml names a rule that does not exist"


def test_stage_rules_pass_their_threads_on():
    for name, block in rule_blocks().items():
        if "stage_script(" in block:
            assert "--threads {threads}" in block, name


def test_precedence_table_config_dataset():
    table = {"default": {"threads": 1, "mem_mb": 100, "runtime": 5}, "x": {"threads": 2, "mem_mb": 300, "runtime": 9}}
    config = {"resources": {"x": {"mem_mb": 400}},
              "datasets": {"big": {"overrides": {"resources": {"x": {"runtime": 60}}}}, "small": {}}}
    assert resources.rule_resources(table, {}, "y") == table["default"]
    assert resources.rule_resources(table, config, "x") == {"threads": 2, "mem_mb": 400, "runtime": 9}
    assert resources.rule_resources(table, config, "x", "small") == {"threads": 2, "mem_mb": 400, "runtime": 9}
    assert resources.rule_resources(table, config, "x", "big") == {"threads": 2, "mem_mb": 400, "runtime": 60}


def test_bad_tables_and_configs_are_refused(tmp_path):
    bad = tmp_path / "r.yaml"
    bad.write_text("default: {threads: 1, mem_mb: 10, runtime: 1}\nx: {threads: 0, mem_mb: 1, runtime: 1}\n")
    with pytest.raises(ConfigError, match=r"x.threads: 0 is not a positive integer"):
        resources.load_table(bad)
    bad.write_text("x: {threads: 1, mem_mb: 1, runtime: 1}\n")
    with pytest.raises(ConfigError, match="default"):
        resources.load_table(bad)
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    with pytest.raises(ConfigError, match=r"config key 'resources.distill_map'.*'mem' was unexpected"):
        validate_config({**config, "resources": {"distill_map": {"mem": 3}}})
    resolved = validate_config({**config, "resources": {"distill_map": {"mem_mb": "4000"}}})  # --config gives strings
    assert resolved["resources"]["distill_map"]["mem_mb"] == 4000


def test_suggestion_policy():
    assert resources.suggest(100.0, 10.0) == {"mem_mb": 512, "runtime": 5}
    assert resources.suggest(432.0, 618.0) == {"mem_mb": 768, "runtime": 31}


def test_dry_run_shows_table_config_and_profile_overrides(tmp_path):
    """The numbers a job is scheduled with: table, --config resources=..., --set-resources / --set-threads."""
    out = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "-s", str(REPO / "Snakefile"), "--configfile", str(REPO / "config.yaml"),
         "--set-resources", "cut_slim:mem_mb=999", "--set-threads", "distill_map=1", "--directory", str(tmp_path),
         "--cores", "2", "demo", "--config", "resources={distill_map: {mem_mb: 4321}, intake: {runtime: 11}}"],
        capture_output=True, text=True, timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    jobs, threads = {}, {}
    for block in re.split(r"\n(?=rule \w+:)", out.stdout + out.stderr):
        name = re.match(r"rule (\w+):", block)
        res = re.search(r"resources: (.*)", block)
        if name and res:
            jobs[name.group(1)] = dict(kv.split("=", 1) for kv in res.group(1).split(", "))
            found = re.search(r"threads: (\d+)", block)
            threads[name.group(1)] = int(found.group(1)) if found else 1
    table = resources.load_table()
    assert jobs["render_views"]["mem_mb"] == str(table["render_views"]["mem_mb"])  # the table
    assert jobs["render_views"]["runtime"] == str(table["render_views"]["runtime"])
    assert threads["vit_features"] == table["vit_features"]["threads"]
    assert jobs["distill_map"]["mem_mb"] == "4321" and jobs["intake"]["runtime"] == "11"  # config
    assert jobs["intake"]["mem_mb"] == str(table["intake"]["mem_mb"])  # the rest of the entry stays
    assert jobs["cut_slim"]["mem_mb"] == "999" and threads["distill_map"] == 1  # --set-resources / --set-threads


def test_threads_reach_torch_and_the_environment():
    code = (
        "import os, sys; sys.path.insert(0, %r)\n"
        "from nssm.cli import _limit_threads\n"
        "_limit_threads(1)\n"
        "import torch\n"
        "print(torch.get_num_threads(), os.environ['IGL_NUM_THREADS'], os.environ['OMP_NUM_THREADS'])\n"
    ) % str(REPO)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["1", "1", "1"], out.stderr


def test_benchmark_files_map_to_rules_and_artifacts_add_their_peak(tmp_path):
    patterns = resources_table.benchmark_patterns()
    names = {"intake.tsv": "intake", "cut-slim-A.tsv": "cut_slim", "evaluate-nssm.tsv": "evaluate",
             "evaluate-zoomout.tsv": "evaluate", "figures.tsv": "pair_figures", "distill-map.tsv": "distill_map"}
    for filename, rule in names.items():
        assert resources_table._rule_of(filename, patterns) == rule, filename
    from nssm.artifact import write_artifact
    from conftest import intake_arrays

    bench = tmp_path / "results" / "toy" / "benchmarks" / "shapes" / "s1"
    bench.mkdir(parents=True)
    (bench / "intake.tsv").write_text("s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
                                      "4.89\t0:00:04\t100.90\t271.61\t46.22\t60.81\t0.02\t0.22\t27.04\t1.49\n")
    write_artifact(tmp_path / "results/toy/shapes/s1/intake.h5", "intake", intake_arrays(), params={})
    rows = resources_table.collect(tmp_path / "results", patterns, "t")
    assert len(rows) == 1 and rows[0]["rule"] == "intake" and rows[0]["s"] == 4.89 and rows[0]["max_rss"] == 100.9
    assert rows[0]["artifact_peak_rss_mb"] > 10 and np.isfinite(rows[0]["artifact_wall_s"])
    snapshot = tmp_path / "m.tsv"
    resources_table.write_snapshot(rows, snapshot)
    back = resources.read_measured(snapshot)
    assert back[0]["rule"] == "intake" and back[0]["max_rss"] == pytest.approx(100.9)
    summary = resources.summarise(back)["intake"]
    assert summary["rss_max"] == pytest.approx(max(100.9, rows[0]["artifact_peak_rss_mb"]), abs=0.01)


def test_docs_resources_table_is_current():
    expected = resources.markdown(resources.read_measured(), resources.load_table())
    assert (REPO / "docs" / "resources.md").read_text() == expected, (
        "docs/resources.md is stale: run `python scripts/resources_table.py > docs/resources.md`"
    )


def test_every_request_covers_its_measured_peak():
    table = resources.load_table()
    for rule, m in resources.summarise(resources.read_measured()).items():
        entry = {**table["default"], **table.get(rule, {})}
        assert entry["mem_mb"] >= m["rss_max"], f"{rule}: mem_mb {entry['mem_mb']} < measured peak {m['rss_max']:.0f} MB"
        assert entry["runtime"] * 60 >= m["s_max"], f"{rule}: runtime {entry['runtime']} min < slowest job {m['s_max']:.0f} s"
