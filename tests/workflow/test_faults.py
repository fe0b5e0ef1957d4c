"""Fault injection with real processes: a stage killed mid-run, poisoned inputs in a batch, damaged artifacts.

(a) distill-map is SIGKILLed after its first checkpoints: nothing that reads as complete is left and
    the rerun resumes and ends with exactly the artifact of an uninterrupted run.
(b) a batch on a copy of the workflow (real intake, test doubles after it) where five inputs are
    poisoned (genus 3, a hole beyond the limit, NaN coordinates, a truncated file, a missing file):
    with --keep-going every other pair finishes, and the batch report names each failed pair with
    the specific error of its input.
(c) artifacts damaged after the fact (truncated HDF5, an interrupted write's file under the final
    name) are refused by the reader, moved aside by the DAG and recomputed.
"""

import html
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest
import yaml

from nssm.artifact import read_artifact, write_artifact
from nssm.errors import ArtifactError
from nssm.data.meshio import write_off

from conftest import REPO, copy_workflow, icosphere

FAULTS = {"injected": 0, "survived": 0}


def _survived(n=1):
    FAULTS["survived"] += n


@pytest.fixture(scope="module", autouse=True)
def _fault_count():
    yield
    print(f"\nfaults injected: {FAULTS['injected']}, survived: {FAULTS['survived']}")


# ----------------------------------------------------------------------------- (a) a killed stage


def _pair_artifacts(folder):
    """cut-slim A and B (a sphere and a stretched copy) and lift-matches with noisy matches."""
    from nssm.param.cut import cut_to_square
    from nssm.layout import layout_of
    from nssm.param.slim import parameterise

    V, F = icosphere(2)
    paths = {}
    for side, scale in (("A", (1.0, 1.0, 1.0)), ("B", (1.3, 0.9, 1.0))):
        Vs = V * np.array(scale)
        cones = np.argmax(Vs @ np.eye(3).T, axis=0)
        cut = cut_to_square(Vs, F, cones, 1)
        param = parameterise(cut)
        arrays = {"uv": param.uv, "xyz": cut.V * param.scale, "faces": cut.F, "vertex_origin": cut.vertex_origin,
                  "boundary": cut.boundary, "corners": cut.corners, "twins": cut.twins,
                  "twin_pivot": cut.twin_pivot, "twin_angle": cut.twin_angle}
        arrays = {k: np.asarray(v, dtype=f.dtype) for k, v in arrays.items()
                  for f in layout_of("cut-slim").fields if f.name == k}
        paths[side] = write_artifact(folder / f"cut-slim-{side}.h5", "cut-slim", arrays, params={},
                                     attrs={"side": side, "C": float(param.scale), "centre": 1})
    rng = np.random.default_rng(3)
    k, n_faces = 400, len(F)
    src_face = rng.integers(0, n_faces, k)
    tgt_face = np.where(rng.random(k) < 0.8, src_face, rng.integers(0, n_faces, k))  # 20 % outliers
    bary = rng.dirichlet([1.0, 1.0, 1.0], k)
    matches = {"src_face": src_face, "src_bary": bary, "tgt_face": tgt_face, "tgt_bary": bary,
               "view": np.zeros(k, dtype=np.int64), "similarity": np.ones(k, dtype=np.float32),
               "mutual": np.ones(k, dtype=bool)}
    paths["matches"] = write_artifact(folder / "lift-matches.h5", "lift-matches", matches, params={})
    return paths


# surface pl: the kill/resume path is the same for both surfaces, pl needs no overfit artifact
DISTILL_FLAGS = ["--surface", "pl", "--iterations", "60", "--checkpoint-every", "5", "--n-domain", "128", "--n-boundary", "32",
                 "--n-matches", "64", "--outlier-every", "40", "--warmup", "10", "--threads", "1"]


def _distill_argv(paths, out):
    return [sys.executable, str(REPO / "stages" / "distill-map.py"), "--cut-a", str(paths["A"]),
            "--cut-b", str(paths["B"]), "--matches", str(paths["matches"]), "--out", str(out), *DISTILL_FLAGS]


def _checkpoint_iteration(path) -> int:
    import torch

    try:
        return int(torch.load(path, weights_only=True)["iteration"])
    except Exception:  # replaced at this instant
        return 0


def test_killed_distill_map_leaves_nothing_complete_and_resumes_to_the_same_result(tmp_path):
    import torch  # noqa: F401  (imported before the runs start, so polling the checkpoint is quick)

    paths = _pair_artifacts(tmp_path)
    straight = tmp_path / "straight" / "distill-map.h5"
    out = tmp_path / "killed" / "distill-map.h5"
    straight.parent.mkdir()
    out.parent.mkdir()
    checkpoint = out.with_name(out.name + ".checkpoint")
    # the uninterrupted run and the one to be killed side by side (one thread each)
    reference = subprocess.Popen(_distill_argv(paths, straight), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                 text=True)
    log = open(tmp_path / "killed.log", "w")
    proc = subprocess.Popen(_distill_argv(paths, out), stdout=log, stderr=subprocess.STDOUT)
    FAULTS["injected"] += 1
    deadline = time.time() + 240
    # kill once a few checkpoints exist: mid-run, well before the end
    while time.time() < deadline and proc.poll() is None:
        if checkpoint.exists() and _checkpoint_iteration(checkpoint) >= 15:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "distill-map finished before it could be killed; raise --iterations"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    log.close()
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists(), "a killed stage must not leave its artifact"
    for leftover in out.parent.glob(".distill-map.h5.tmp-*"):
        with pytest.raises(ArtifactError):
            read_artifact(leftover, "distill-map")
    assert checkpoint.exists()

    killed_at = _checkpoint_iteration(checkpoint)
    rerun = subprocess.run(_distill_argv(paths, out), capture_output=True, text=True, timeout=300)
    _, err = reference.communicate(timeout=300)
    assert reference.returncode == 0, err[-2000:]
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert "resuming" in rerun.stderr and not checkpoint.exists()
    a, b = read_artifact(straight, "distill-map"), read_artifact(out, "distill-map")
    for name in ("h_weights", "map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary", "remaining_matches",
                 "loss_total", "loss_matches"):
        assert np.array_equal(a[name], b[name]), name
    assert a.attrs["iterations"] == b.attrs["iterations"] == 60
    _survived()
    print(f"\ndistill-map killed after its checkpoint at iteration {killed_at} of 60, resumed to the same artifact")


# ----------------------------------------------------------------------------- (b), (c) a poisoned batch

FAKE_STAGE = textwrap.dedent(
    """
    # Test double for a stage after intake: records its arguments in its output.
    import json, sys
    from pathlib import Path
    args = sys.argv[1:]
    Path(args[args.index("--out") + 1]).write_text(json.dumps(args))
    """
)

FAKE_EVALUATE = textwrap.dedent(
    """
    # Test double for evaluate: reads the real intake artifacts (so damaged ones fail it) and writes
    # a valid evaluate artifact with fixed scores, so the batch report has numbers for good pairs.
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import numpy as np
    from nssm.artifact import read_artifact, write_artifact
    from nssm.layout import layout_of
    args = sys.argv[1:]
    arg = lambda name: args[args.index(name) + 1]
    for flag in ("--intake-a", "--intake-b"):
        read_artifact(arg(flag), "intake")
    arrays = {"errors": np.full(4, 0.1), "curve_thresholds": np.linspace(0, 0.5, 3), "curve": np.ones(3)}
    for field in layout_of("evaluate").fields:
        if not field.optional and field.name not in arrays:
            shape = tuple(d if isinstance(d, int) else 4 for d in field.shape)
            arrays[field.name] = np.zeros(shape, dtype=field.dtype)
    attrs = {"acc": 0.1, "acc_sym": float("nan"), "bij": 0.0, "inv": 0.0, "n_gt_rows": 4, "n_gt_rows_dropped": 0,
             "method": arg("--map-stage")}
    write_artifact(arg("--out"), "evaluate", arrays, params={}, attrs=attrs)
    """
)


def plate_with_holes(n_holes=3):
    """Boundary of a voxel plate with ``n_holes`` square tunnels: closed, oriented, manifold, genus n_holes."""
    occupied = np.ones((2 * n_holes + 1, 3, 1), dtype=bool)
    occupied[1::2, 1, 0] = False
    verts, faces = {}, []
    eye = np.eye(3, dtype=int)
    for cell in zip(*np.nonzero(occupied)):
        c = np.array(cell)
        for axis in range(3):
            for sign in (1, -1):
                n = c + sign * eye[axis]
                if all(0 <= n[i] < occupied.shape[i] for i in range(3)) and occupied[tuple(n)]:
                    continue
                base = c + (eye[axis] if sign > 0 else 0)
                eu, ev = eye[(axis + 1) % 3], eye[(axis + 2) % 3]
                quad = [verts.setdefault(tuple(p), len(verts)) for p in (base, base + eu, base + eu + ev, base + ev)]
                quad = quad if sign > 0 else quad[::-1]
                faces += [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
    V = np.zeros((len(verts), 3))
    for p, i in verts.items():
        V[i] = p
    return V, np.array(faces, dtype=np.int64)


# shape -> (how it is poisoned, what the report must say about it)
POISONED = {
    "genus3": ("genus 3", "the mesh has genus 3"),
    "holes": ("a hole of 5 edges, limit 0", "1 holes with [5] boundary edges"),
    "nans": ("a NaN vertex", "NaN or infinite coordinates"),
    "cut_short": ("a truncated file", "file is truncated"),
    "missing": ("a missing file", "file does not exist"),
}
GOOD_PAIRS = [("s1", "s2"), ("s2", "s1")]


def _write_meshes(meshes):
    meshes.mkdir()
    V, F = icosphere(2)
    write_off(meshes / "s1.off", *icosphere(1))
    write_off(meshes / "s2.off", V, F)
    write_off(meshes / "genus3.off", *plate_with_holes(3))
    write_off(meshes / "holes.off", V, F[~(F == 0).any(1)])
    Vn = V.copy()
    Vn[3] = np.nan
    write_off(meshes / "nans.off", Vn, F)
    lines = (meshes / "s2.off").read_text().splitlines()
    (meshes / "cut_short.off").write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    pairs = GOOD_PAIRS + [("s1", bad) if i % 2 else (bad, "s2") for i, bad in enumerate(POISONED)]
    (meshes / "pairs.txt").write_text("".join(f"{a}\t{b}\n" for a, b in pairs))
    for a, b in pairs:
        (meshes / f"{a}_to_{b}.gt.txt").write_text("# placeholder: read by no test double\n")
    return pairs


def snakemake(root, *args, check=True):
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", *args], cwd=root,
                          capture_output=True, text=True, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


@pytest.fixture(scope="module")
def poisoned_batch(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    copy_workflow(root, lambda name: FAKE_EVALUATE if name == "evaluate.py" else FAKE_STAGE)
    pairs = _write_meshes(root / "meshes")
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    config["datasets"] = {"toy": {"adapter": "toy", "root": "meshes", "pairs": "meshes/pairs.txt"}}
    (root / "config.yaml").write_text(yaml.safe_dump(config))
    FAULTS["injected"] += len(POISONED)
    started = time.perf_counter()
    run = snakemake(root, "--keep-going", "report", check=False)
    print(f"\npoisoned batch of {len(pairs)} pairs: {time.perf_counter() - started:.1f} s")
    return root, pairs, run


def test_poisoned_inputs_fail_alone_and_the_report_names_their_errors(poisoned_batch):
    root, pairs, run = poisoned_batch
    assert run.returncode != 0  # the batch reports its failures...
    toy = root / "results" / "toy"
    for src, tgt in GOOD_PAIRS:  # ...but every good pair finished, ours and the baselines
        for method in ("nssm", "zoomout"):
            assert read_artifact(toy / "pairs" / src / tgt / f"evaluate-{method}.h5", "evaluate").attrs["acc"] == 0.1
    page = html.unescape((root / "results" / "bench" / "toy.html").read_text())
    items = page.split("<li>")[1:]  # the list of failed pairs, one item per pair and method
    for shape, (_, message) in POISONED.items():
        assert not (toy / "shapes" / shape / "intake.h5").exists()
        (src, tgt), = [p for p in pairs if shape in p]
        named = [item for item in items if f"{src} -> {tgt}" in item and message in item]
        assert named, f"the report does not list {src} -> {tgt} with the error of {shape}: {message!r}"
        _survived()
    assert "0.100" in page  # the good pairs' scores


def test_damaged_artifacts_are_refused_moved_aside_and_recomputed(poisoned_batch):
    root, _, _ = poisoned_batch
    shapes = root / "results" / "toy" / "shapes"
    truncated, interrupted = shapes / "s1" / "intake.h5", shapes / "s2" / "intake.h5"
    data = truncated.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])  # a copy cut short / a full disk
    with h5py.File(interrupted, "r+") as h5:  # what a killed writer leaves, under the final name
        h5.attrs["nssm_complete"] = False
    FAULTS["injected"] += 2
    for path in (truncated, interrupted):
        with pytest.raises(ArtifactError, match="truncated|incomplete"):
            read_artifact(path, "intake")
    dry = snakemake(root, "-n", "--keep-going", "report")
    assert dry.stderr.count("moved to intake.h5.corrupt, it will be recomputed") == 2
    intake_jobs = [block for block in (dry.stdout + dry.stderr).split("\nrule ") if block.startswith("intake:")]
    for shape in ("s1", "s2"):
        assert any(f"shape={shape}\n" in block for block in intake_jobs), f"intake of {shape} is not rerun"
    run = snakemake(root, "--keep-going", "report", check=False)
    for path in (truncated, interrupted):
        assert read_artifact(path, "intake").attrs["nssm_complete"]
        assert path.with_name("intake.h5.corrupt").exists()
        _survived()
    evaluation = root / "results" / "toy" / "pairs" / "s1" / "s2" / "evaluate-nssm.h5"
    assert evaluation.stat().st_mtime > truncated.stat().st_mtime  # downstream recomputed after the repair
    assert "intake.h5.corrupt" not in run.stderr  # nothing damaged is left the second time


def test_damage_tells_damaged_artifacts_from_foreign_files(tmp_path):
    from nssm.artifact import damage
    from conftest import intake_arrays

    good = write_artifact(tmp_path / "good.h5", "intake", intake_arrays(), params={})
    data = good.read_bytes()
    assert damage(good) is None
    cases = {"empty.h5": b"", "signature.h5": data[:4], "half.h5": data[: len(data) // 2]}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
    assert damage(tmp_path / "empty.h5") == "empty file"
    assert "signature" in damage(tmp_path / "signature.h5")
    assert "truncated" in damage(tmp_path / "half.h5")
    shutil.copy(good, tmp_path / "interrupted.h5")
    with h5py.File(tmp_path / "interrupted.h5", "r+") as h5:
        h5.attrs["nssm_complete"] = False
    assert "incomplete" in damage(tmp_path / "interrupted.h5")
    (tmp_path / "foreign.h5").write_text('["a test double wrote this"]')
    assert damage(tmp_path / "foreign.h5") is None  # foreign, not damaged: read_artifact refuses it
