"""Stage scripts run by hand; pair lists and adapters read the bundled formats."""

import subprocess
import sys

import pytest

from nssm.data.datasets import ADAPTERS, adapter, read_pairs
from nssm.errors import DatasetError
from nssm.catalog import STAGES

from conftest import REPO


@pytest.mark.parametrize("stage", STAGES, ids=[s.id for s in STAGES])
def test_every_stage_has_help_naming_inputs_outputs_parameters(stage):
    import importlib

    spec = importlib.import_module(f"nssm.stages.{stage.module}").SPEC
    assert spec.id == stage.id and spec.section in (stage.module, None)  # one name per stage
    out = subprocess.run([sys.executable, REPO / "stages" / f"{stage.id}.py", "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "inputs:" in out.stdout and "outputs:" in out.stdout and ("--out PATH" in out.stdout or "--out-dir PATH" in out.stdout)
    if spec.section is not None:  # ZoomOut, BIM, the figures and the export have no tunable parameters
        assert "parameters (config section" in out.stdout


def test_unimplemented_stage_fails_loudly_and_writes_nothing(tmp_path):
    """Every stage has landed; the not-implemented path stays for new stages: exit 3, nothing written."""
    script = tmp_path / "pending-stage.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(REPO)!r})\n"
        "from nssm.cli import add_io, not_implemented, run_stage, stage_parser\n"
        "parser = stage_parser('distill-map', 'a stage that has not landed', 'distill_map')\n"
        "add_io(parser, {'cut_a': 'x'}, {'out': 'y'})\n"
        "sys.exit(run_stage('distill-map', __file__, parser, 'distill_map', not_implemented('distill-map', 'X')))\n"
    )
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = subprocess.run([sys.executable, script, "--cut-a", str(tmp_path / "a.h5"), "--out", str(out_dir / "o.h5")],
                         capture_output=True, text=True)
    assert out.returncode == 3, out.stderr
    assert "stage distill-map is not implemented yet" in out.stderr
    assert not list(out_dir.iterdir())


def test_intake_stage_reports_bad_input_without_traceback(tmp_path):
    bad = tmp_path / "bad.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n")
    out = subprocess.run(
        [sys.executable, REPO / "stages" / "intake.py", "--mesh", bad, "--out", tmp_path / "i.h5"],
        capture_output=True, text=True,
    )
    assert out.returncode == 2
    assert "error: stage intake failed:" in out.stderr and "truncated" in out.stderr and str(bad) in out.stderr
    assert "Traceback" not in out.stderr


def test_in_the_workflow_a_failing_stage_puts_its_error_line_on_the_console_too(tmp_path):
    # as stage_shell runs a stage (workflow/rules/common.smk): log gets everything, fd 3 is the console
    bad = tmp_path / "bad.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n")
    log = tmp_path / "intake.log"
    cmd = (f"NSSM_CONSOLE_FD=3 NSSM_LOG={log} {sys.executable} {REPO / 'stages' / 'intake.py'} --mesh {bad} "
           f"--out {tmp_path / 'i.h5'} 3>&2 > {log} 2>&1")
    out = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True)
    assert out.returncode == 2
    console = out.stderr.strip().splitlines()
    assert len(console) == 1 and console[0].startswith("[intake] error: stage intake failed:")
    assert "truncated" in console[0] and "error: stage intake failed:" in log.read_text()


def test_status_lines_of_long_loops_reach_the_console_at_most_every_interval(monkeypatch):
    import os

    from nssm import progress

    read_end, write_end = os.pipe()
    monkeypatch.setenv("NSSM_CONSOLE_FD", str(write_end))
    monkeypatch.setattr(progress, "_stream", None)
    monkeypatch.setattr(progress, "_started", {})
    monkeypatch.setattr(progress, "_last", {})
    monkeypatch.setattr(progress, "INTERVAL", 3600.0)
    progress.set_label("distill-map a->b")
    for i in range(1, 101):
        progress.tick("distill", i, 100)  # an hour has not passed: nothing, and no last line either
    monkeypatch.setattr(progress, "INTERVAL", 0.0)
    progress.tick("distill", 50, 100)
    progress.tick("distill", 100, 100)
    progress._console().flush()
    os.close(write_end)
    lines = os.fdopen(read_end).read().splitlines()
    assert len(lines) == 2 and lines[0].startswith("[distill-map a->b] distill: 50/100 iterations (50%")
    assert lines[1].startswith("[distill-map a->b] distill: 100/100 iterations (100%") and "left" not in lines[1]


def test_pair_lists_in_every_bundled_format(tmp_path):
    path = tmp_path / "p.txt"
    path.write_text("# comment\na\tb\n\nc,d\ne  f")  # no trailing newline, like TOSCA's list
    assert read_pairs(path) == [("a", "b"), ("c", "d"), ("e", "f")]
    assert read_pairs(path, limit=2) == [("a", "b"), ("c", "d")]
    path.write_text("a b c\n")
    with pytest.raises(DatasetError, match="p.txt:1: expected two shape names"):
        read_pairs(path)
    with pytest.raises(DatasetError, match="does not exist"):
        read_pairs(tmp_path / "none.txt")


@pytest.mark.parametrize(
    "name, pairs, count",
    [("faust_r", "faust_r/pairs.txt", 97), ("shrec07", "shrec07/pairs.txt", None),
     ("shrec19", "shrec19/pairs.txt", 30), ("tosca_noniso", "tosca_noniso/test_pairs.txt", 95)],
)
def test_adapters_find_every_file_of_the_dev_data(shared_data, name, pairs, count):
    pair_list = read_pairs(shared_data / pairs)
    if count:
        assert len(pair_list) == count
    root = shared_data / name
    for src, tgt in pair_list:
        for shape in (src, tgt):
            assert adapter(name).mesh_path(root, shape).is_file(), (name, shape)
        for gt in adapter(name).ground_truth_paths(root, src, tgt):
            assert gt.is_file(), (name, gt)
    assert set(ADAPTERS) == {"toy", "faust_r", "shrec07", "shrec19", "tosca_noniso", "files"}  # files: no data set


def test_console_lines_name_the_job_by_its_output():
    from nssm.cli import _job_label

    assert _job_label("distill-map", "/r/toy/pairs/a/b/distill-map.h5") == "distill-map a->b"
    assert _job_label("pair-figures", "/r/toy/pairs/a/b/figures") == "pair-figures a->b"
    assert _job_label("intake", "/r/toy/shapes/s1/intake.h5") == "intake s1"
    assert _job_label("intake", "/tmp/i.h5") == "intake"


def test_shrec07_extra_holds_within_class_genus_0_pairs_that_bim_does_not(shared_data):
    """data/shrec07_extra/pairs.txt: its README's rule (meshes 1-2, 3-4, 5-6 of each class) on the shipped meshes."""
    import yaml

    entry = yaml.safe_load((REPO / "config.yaml").read_text())["datasets"]["shrec07_extra"]
    pair_list = read_pairs(REPO / entry["pairs"])
    refused = {"5", "21", "22", "23", "24", "26", "101", "102", "103", "104", "105", "106", "121", "163"}  # genus > 0
    bim = {frozenset(p) for p in read_pairs(shared_data / "shrec07" / "pairs.txt")}
    assert len(pair_list) == 45 and len(set(pair_list)) == 45
    root = shared_data / "shrec07"
    for src, tgt in pair_list:
        a, b = int(src), int(tgt)
        assert b == a + 1 and a % 2 == 1 and (a - 1) // 20 == (b - 1) // 20, (src, tgt)  # one class, meshes 1-2/3-4/5-6
        assert not {src, tgt} & refused and frozenset((src, tgt)) not in bim
        for shape in (src, tgt):
            assert adapter("shrec07").mesh_path(root, shape).is_file()
        assert all(gt.is_file() for gt in adapter("shrec07").ground_truth_paths(root, src, tgt))
