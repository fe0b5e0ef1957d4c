"""Stage scripts run by hand; pair lists and adapters read the bundled formats."""

import subprocess
import sys

import pytest

from nssm.datasets import ADAPTERS, adapter, read_pairs
from nssm.errors import DatasetError
from nssm.layouts import BASELINE_STAGES, STAGES

from conftest import REPO


@pytest.mark.parametrize("stage", STAGES + BASELINE_STAGES)
def test_every_stage_has_help_naming_inputs_outputs_parameters(stage):
    out = subprocess.run([sys.executable, REPO / "stages" / f"{stage}.py", "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "inputs:" in out.stdout and "outputs:" in out.stdout and "--out PATH" in out.stdout
    if stage not in BASELINE_STAGES:  # baselines have no tunable parameters
        assert "parameters (config section" in out.stdout


def test_unimplemented_stage_fails_loudly_and_writes_nothing(tmp_path):
    pending = [s for s in STAGES if "not_implemented(" in (REPO / "stages" / f"{s}.py").read_text()]
    if not pending:
        pytest.skip("every stage is implemented")
    stage = pending[0]
    help_text = subprocess.run([sys.executable, REPO / "stages" / f"{stage}.py", "--help"], capture_output=True,
                               text=True).stdout
    # pass a dummy path for every required PATH option
    options = sorted(set(part.split()[0] for part in help_text.split("--")[1:] if " PATH" in part.split("\n")[0]))
    argv = [arg for opt in options for arg in (f"--{opt}", str(tmp_path / f"{opt}.h5"))]
    if "--side" in help_text:
        argv += ["--side", "A"]
    out = subprocess.run([sys.executable, REPO / "stages" / f"{stage}.py", *argv], capture_output=True, text=True)
    assert out.returncode == 3, out.stderr
    assert f"stage {stage} is not implemented yet" in out.stderr
    assert not list(tmp_path.iterdir())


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
    assert set(ADAPTERS) == {"toy", "faust_r", "shrec07", "shrec19", "tosca_noniso"}
