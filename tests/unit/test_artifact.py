"""The artifact contract: atomic writes, provenance, and a reader that refuses anything doubtful."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from nssm import artifact
from nssm import layout as layouts
from nssm.artifact import StageClock, read_artifact, write_artifact
from nssm.errors import ArtifactError

from conftest import REPO, intake_arrays


def write(path, **kwargs):
    return write_artifact(path, "intake", intake_arrays(), params={"a": 1}, **kwargs)


def test_round_trip_with_provenance(tmp_path):
    source = tmp_path / "input.txt"
    source.write_text("mesh")
    path = write(tmp_path / "a.h5", inputs={"mesh": source}, seed=7, code_fingerprint="f00", clock=StageClock())
    art = read_artifact(path, "intake")
    assert np.array_equal(art["faces"], intake_arrays()["faces"])
    assert art.params == {"a": 1}
    assert art.inputs["mesh"]["sha256"] == artifact.file_sha256(source)
    assert art.attrs["seed"] == 7 and art.attrs["code_fingerprint"] == "f00"
    assert art.attrs["wall_seconds"] >= 0 and art.attrs["peak_rss_mb"] > 10
    assert not list(tmp_path.glob(".*tmp*"))


def test_layout_is_enforced_on_write(tmp_path):
    arrays = intake_arrays()
    arrays["faces"] = arrays["faces"].astype(np.float64)  # an int64 field: float64 does not convert without loss
    with pytest.raises(ArtifactError, match="'faces'.*dtype float64, layout says int64"):
        write_artifact(tmp_path / "a.h5", "intake", arrays, params={})
    arrays = intake_arrays()
    arrays["input_vertex_index"] = arrays["input_vertex_index"][:-1]
    with pytest.raises(ArtifactError, match="dimension 'n'"):
        write_artifact(tmp_path / "a.h5", "intake", arrays, params={})
    arrays = intake_arrays()
    del arrays["transform"]
    with pytest.raises(ArtifactError, match="must write datasets \\['transform'\\]"):
        write_artifact(tmp_path / "a.h5", "intake", arrays, params={})
    assert not list(tmp_path.iterdir())


def test_lossless_dtypes_are_converted_lossy_ones_and_undocumented_attributes_refused(tmp_path):
    arrays = intake_arrays()
    arrays["faces"] = arrays["faces"].astype(np.int32)  # int32 -> the layout's int64: no loss
    art = read_artifact(write_artifact(tmp_path / "a.h5", "intake", arrays, params={}), "intake")
    assert art["faces"].dtype == np.int64 and np.array_equal(art["faces"], intake_arrays()["faces"])
    arrays["vertices"] = arrays["vertices"].astype(np.float32)  # float32 -> float64: no loss either
    write_artifact(tmp_path / "b.h5", "intake", arrays, params={})
    arrays = intake_arrays()
    arrays["transform"] = arrays["transform"].astype(np.float16).astype(np.complex64)  # not a lossless cast
    with pytest.raises(ArtifactError, match="dataset 'transform' of stage 'intake' has dtype complex64"):
        write_artifact(tmp_path / "c.h5", "intake", arrays, params={})
    with pytest.raises(ArtifactError, match=r"writes attributes \['colour'\] that its layout does not document"):
        write_artifact(tmp_path / "d.h5", "intake", intake_arrays(), params={}, attrs={"area": 1.0, "colour": "red"})
    assert not (tmp_path / "c.h5").exists() and not (tmp_path / "d.h5").exists()


def test_foreign_older_truncated_and_incomplete_files_are_refused(tmp_path):
    path = write(tmp_path / "a.h5")
    with pytest.raises(ArtifactError, match="expected an artifact of stage 'cut-slim'.*written by 'intake'"):
        read_artifact(path, "cut-slim")

    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as h5:
        h5["x"] = np.zeros(3)
        h5.attrs["nssm_complete"] = True
    with pytest.raises(ArtifactError, match="not nssm"):
        read_artifact(foreign, "intake")

    older = tmp_path / "older.h5"
    write(older)
    with h5py.File(older, "a") as h5:
        h5.attrs["nssm_layout_version"] = layouts.LAYOUT_VERSION - 1
    with pytest.raises(ArtifactError, match="layout version 0 but this nssm reads version 1"):
        read_artifact(older, "intake")

    truncated = tmp_path / "truncated.h5"
    data = path.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ArtifactError, match="truncated"):
        read_artifact(truncated, "intake")

    incomplete = tmp_path / "incomplete.h5"
    write(incomplete)
    with h5py.File(incomplete, "a") as h5:
        del h5.attrs["nssm_complete"]
    with pytest.raises(ArtifactError, match="incomplete"):
        read_artifact(incomplete, "intake")

    with pytest.raises(ArtifactError, match="does not exist -- run stage 'intake' first"):
        read_artifact(tmp_path / "missing.h5", "intake")


def test_crash_during_write_leaves_previous_artifact(tmp_path, monkeypatch):
    path = write(tmp_path / "a.h5")
    before = path.read_bytes()

    class Exploding(StageClock):
        def seconds(self):
            raise RuntimeError("simulated crash in the middle of writing")

    with pytest.raises(RuntimeError):
        write(path, clock=Exploding())
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]


def test_sigkill_during_write_leaves_nothing_that_reads_as_complete(tmp_path):
    # A real process is killed between writing the datasets and marking the file complete.
    target = tmp_path / "killed.h5"
    script = textwrap.dedent(
        f"""
        import sys, time
        sys.path.insert(0, {str(REPO / 'tests')!r})
        from nssm.artifact import StageClock, write_artifact
        from conftest import intake_arrays
        class Slow(StageClock):
            def seconds(self):
                time.sleep(60)
                return 0.0
        write_artifact({str(target)!r}, "intake", intake_arrays(), params={{}}, clock=Slow())
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.time() + 60
    while not list(tmp_path.glob(".killed.h5.tmp-*")) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not target.exists()
    leftovers = list(tmp_path.glob(".killed.h5.tmp-*"))
    assert leftovers, "the temporary file should be what the killed process left"
    with pytest.raises(ArtifactError):
        read_artifact(leftovers[0], "intake")
    assert artifact.remove_stale_temporaries(tmp_path, min_age_s=0) == leftovers  # what the workflow cleans


def test_stale_temporaries_of_dead_writers_are_removed_and_live_ones_kept(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # its PID names no process any more
    live = os.getpid()
    shape = tmp_path / "toy" / "shapes" / "s1"
    shape.mkdir(parents=True)
    write(shape / "intake.h5")
    files = {
        f".intake.h5.tmp-{dead.pid}": "removed",  # an artifact writer killed before its rename
        f"distill-map.h5.checkpoint.tmp{dead.pid}": "removed",  # torch.save of a checkpoint, killed
        f".transfer.png.tmp-{dead.pid}": "removed",
        f".render-views.h5.tmp-{live}": "kept",  # its writer is alive
        f"overfit-fB.h5.checkpoint.tmp{live}": "kept",
        f".fresh.h5.tmp-{dead.pid}": "kept (too recent)",  # may be a live writer on another host
        "notes.tmp-1.txt": "kept (not a temporary)",
        f"intake.h5.tmp{dead.pid}": "kept (not a temporary)",
        ".intake.h5.tmp-abc": "kept (not a temporary)",
    }
    old = time.time() - 3600
    for name, fate in files.items():
        path = shape / name
        path.write_bytes(b"partial")
        if "recent" not in fate:
            os.utime(path, (old, old))
    removed = artifact.remove_stale_temporaries(tmp_path)
    assert sorted(p.name for p in removed) == sorted(n for n, fate in files.items() if fate == "removed")
    left = {p.name for p in shape.iterdir()}
    assert left == {"intake.h5"} | {n for n, fate in files.items() if fate != "removed"}
    read_artifact(shape / "intake.h5", "intake")
    assert artifact.remove_stale_temporaries(tmp_path) == []
    assert artifact.remove_stale_temporaries(tmp_path / "absent") == []


def test_docs_table_matches_layouts():
    assert (REPO / "docs" / "artifacts.md").read_text() == layouts.markdown(), (
        "docs/artifacts.md is stale: run `python -m nssm.layout > docs/artifacts.md`"
    )
