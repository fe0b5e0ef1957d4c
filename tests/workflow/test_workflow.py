"""The Snakemake DAG: job lists, schema rejection, the rerun rules, and a smoke run on the toy pair."""

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml

from nssm.artifact import read_artifact
from nssm.data.meshio import write_off

from conftest import REPO, copy_workflow, icosphere

PER_SHAPE = {"intake", "render_views", "vit_features"}
# overfit (side B) is in the DAG with distill_map.surface: neural (the default); side A only with
# neural_smoothness: surface_map
PER_PAIR = {"align", "lift_matches", "cone_selection", "overfit", "distill_map", "refine_map", "baseline_icp"}
BASELINES = {"baseline_zoomout", "baseline_icp"}  # not needed by `demo`
# ours (nssm = refine-map's map, nssm_distill = distill-map's, nssm_zoomout = refine-map's ZoomOut vertex map)
# and the baselines zoomout, zoomout_unit, zoomout_paper, icp
EVALUATIONS = 7


def snakemake(*args, cwd=REPO, check=True):
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "--cores", "2", *args], cwd=cwd, capture_output=True, text=True
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def repo_workflow(workdir):
    """Arguments that run the repository's own workflow and config with ``workdir`` as the working
    directory: results and Snakemake's metadata go there, never to the repository's ``results/``
    (which may hold a `make demo` run)."""
    return ["-s", str(REPO / "Snakefile"), "--configfile", str(REPO / "config.yaml"), "--directory", str(workdir)]


@pytest.fixture
def repo(tmp_path):
    """The repository's workflow in an empty working directory: ``planned_jobs(*repo, ...)``."""
    return repo_workflow(tmp_path)


def planned_jobs(*args, cwd=REPO) -> dict:
    """rule -> count from a dry run's job table (empty when there is nothing to do)."""
    out = snakemake("-n", *args, cwd=cwd)
    text = out.stdout + out.stderr
    if "Nothing to be done" in text:
        return {}
    table = text.split("Job stats:", 1)[1]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.M) if m.group(1) != "total"}


def test_dry_run_lists_every_job_of_the_toy_pair(repo):
    jobs = planned_jobs(*repo, "all")
    assert {k: jobs[k] for k in PER_SHAPE} == {k: 2 for k in PER_SHAPE}
    assert {k: jobs[k] for k in PER_PAIR} == {k: 1 for k in PER_PAIR}
    assert jobs["baseline_zoomout"] == 3  # the README's setting, the same at unit areas, and the paper's
    assert jobs["cut_slim"] == 2 and jobs["evaluate"] == EVALUATIONS
    assert "baseline_bim" not in jobs  # the toy dataset ships no BIM results


def test_dry_run_of_the_faust_dev_pairs_has_per_shape_jobs_once_per_shape(shared_data, repo):
    jobs = planned_jobs(*repo, "--config", "run=faust_r")
    assert {k: jobs[k] for k in PER_SHAPE} == {k: 50 for k in PER_SHAPE}
    assert {k: jobs[k] for k in PER_PAIR} == {k: 97 for k in PER_PAIR}
    assert jobs["cut_slim"] == 194 and jobs["evaluate"] == EVALUATIONS * 97 and "baseline_bim" not in jobs


def test_bim_is_in_the_dag_only_where_the_dataset_ships_its_maps(shared_data, repo):
    jobs = planned_jobs(*repo, "report", "--config", "run=tosca_noniso")
    assert jobs["baseline_bim"] == 95 and jobs["evaluate"] == (EVALUATIONS + 1) * 95 and jobs["report"] == 1
    jobs = planned_jobs(*repo, "baselines", "--config", "run=shrec07")  # SHREC'07 ships errors only: read by the report
    assert "baseline_bim" not in jobs and jobs["evaluate"] == 4 * 17  # zoomout, zoomout_unit, zoomout_paper, icp


def test_refinement_can_be_switched_off(repo):
    jobs = planned_jobs(*repo, "all", "--config", "refine_map={enabled: false}")
    assert "refine_map" not in jobs and jobs["evaluate"] == EVALUATIONS - 2  # nssm is distill-map's map


def test_own_meshes_are_mapped_and_exported_never_evaluated(repo):
    jobs = planned_jobs(*repo, "maps", "--config", "run=mine")  # config.yaml's `mine`: adapter files, no ground truth
    assert jobs["export_map"] == 1 and jobs["maps"] == 1 and jobs["intake"] == 2 and jobs["refine_map"] == 1
    assert "evaluate" not in jobs and not [rule for rule in jobs if rule.startswith("baseline_")]
    # `all` exports the maps of a dataset without ground truth and evaluates the others
    jobs = planned_jobs(*repo, "all", "--config", "run=mine,toy")
    assert jobs["export_map"] == 1 and jobs["evaluate"] == EVALUATIONS and jobs["baseline_zoomout"] == 3
    jobs = planned_jobs(*repo, "maps", "--config", "run=mine", "refine_map={enabled: false}")
    assert jobs["export_map"] == 1 and "refine_map" not in jobs  # then the final map is distill-map's


def test_neural_surface_brings_the_overfit_stages_into_the_dag(repo):
    jobs = planned_jobs(*repo, "all")  # the default: surface neural, neural_smoothness h
    assert jobs["overfit"] == 1  # neural_smoothness h needs f_B only (one job of the rule, side B)
    jobs = planned_jobs(*repo, "all", "--config", "distill_map={surface: neural, neural_smoothness: surface_map}")
    assert jobs["overfit"] == 2  # f_A and f_B
    jobs = planned_jobs(*repo, "all", "--config", "distill_map={surface: pl}")
    assert "overfit" not in jobs


def test_up_axis_match_makes_the_first_shape_of_a_pair_the_others_reference(repo):
    """intake.up_axis match: the toy pair's target reads the source's intake (and only then runs)."""
    out = snakemake("-n", "-p", *repo, "all", "--config", "intake={up_axis: match}")
    commands = [line for line in out.stdout.splitlines() if "stages/intake.py" in line]
    target = [c for c in commands if "creature_B.off" in c]
    source = [c for c in commands if "creature_A.off" in c]
    assert len(target) == len(source) == 1
    assert "--reference " in target[0]
    assert target[0].split("--reference ")[1].split()[0].endswith("shapes/creature_A/intake.h5")
    assert "--reference" not in source[0] and "--up-axis match" in source[0]
    default = snakemake("-n", "-p", *repo, "all")  # the toy's +Y: no reference, no dependency
    assert "--reference" not in default.stdout


def test_vit_features_reach_cone_selection_for_landmark_cones_and_refine_map_only_for_its_landmark_weight(repo):
    """cone_selection.landmark_cones (default on) reads both shapes' vit-features; refine-map reads them only with
    refine_map.landmark_weight above 0 (else a vit-features change would rerun it for nothing)."""

    def commands(*config):
        out = snakemake("-n", "-p", *repo, "all", *(("--config", *config) if config else ()))
        lines = out.stdout.splitlines()
        return ([c for c in lines if "stages/cone-selection.py" in c], [c for c in lines if "stages/refine-map.py" in c])

    cones, refine = commands()
    assert len(cones) == len(refine) == 1
    assert "--features-a " in cones[0] and cones[0].split("--features-b ")[1].split()[0].endswith(
        "shapes/creature_B/vit-features.h5")
    assert "--features-a" not in refine[0]
    cones, refine = commands("cone_selection={landmark_cones: false}", "refine_map={landmark_weight: 1.0}")
    assert "--features-a" not in cones[0] and "--features-a " in refine[0] and "--features-b " in refine[0]


def test_bad_config_stops_the_workflow_by_key_name(repo):
    out = snakemake(*repo, "-n", "--config", "cut_slim={slim_iters: 3}", check=False)
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert "config key 'cut_slim'" in text and "'slim_iters' was unexpected" in text


def test_lint_finds_only_the_explained_findings():
    """`snakemake --lint`: the findings docs/architecture.md explains, and nothing else."""
    out = snakemake("--lint", check=False)
    found, subject = set(), None
    for line in (out.stdout + out.stderr).splitlines():
        header = re.match(r"Lints for (rule \w+|snakefile \S+)", line)
        if header:
            subject = header.group(1)
        item = re.match(r"    \* (.+?):?$", line)
        if item and subject:
            found.add((subject, item.group(1).rstrip(".:")))
    assert found == {
        ("rule report", "No log directive defined"),
        ("rule demo", "No log directive defined"),
        ("rule bench", "No log directive defined"),
        ("rule bench", "Migrate long run directives into scripts or notebooks"),
    }, sorted(found)


FAKE_STAGE = textwrap.dedent(
    """
    # Test double for a stage: records its arguments in its output. Used only to exercise the DAG.
    import json, sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    {extra_import}
    args = sys.argv[1:]
    if "--out-dir" in args:  # figures: the files pair_figures declares
        out = Path(args[args.index("--out-dir") + 1])
        out.mkdir(parents=True, exist_ok=True)
        for name in {figures!r}:
            (out / name).write_text(json.dumps(args))
    else:
        Path(args[args.index("--out") + 1]).write_text(json.dumps(args))
    """
)
FIGURE_FILES = ("cones_cut_A.png", "cones_cut_B.png", "uv_A.png", "uv_B.png", "transfer.png", "transfer_A.ply",
                "transfer_B.ply")


@pytest.fixture(scope="module")
def fake_workflow(tmp_path_factory):
    """A copy of the workflow whose stages after intake are test doubles, on two small spheres."""
    root = tmp_path_factory.mktemp("wf")
    copy_workflow(root, lambda name: FAKE_STAGE.format(
        extra_import="import nssm.cut_helper_for_test" if name == "cut-slim.py" else "", figures=FIGURE_FILES))
    (root / "nssm" / "cut_helper_for_test.py").write_text("VALUE = 1\n")
    meshes = root / "meshes"
    meshes.mkdir()
    for name, sub in (("s1", 1), ("s2", 2)):
        write_off(meshes / f"{name}.off", *icosphere(sub))
    (meshes / "pairs.txt").write_text("s1\ts2\n")
    (meshes / "s1_to_s2.gt.txt").write_text("# ground truth placeholder read by no fake\n")
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    config["datasets"] = {"toy": {"adapter": "toy", "root": "meshes", "pairs": "meshes/pairs.txt"}}
    (root / "config.yaml").write_text(yaml.safe_dump(config))
    snakemake("demo", cwd=root)
    return root


# `demo` itself has no output files: it always runs, writing the page and printing the summary
NOTHING = {"demo": 1}
DOWNSTREAM_OF_CUT = {"cut_slim", "overfit", "distill_map", "refine_map", "evaluate", "pair_figures", "demo"}


def test_nothing_reruns_without_a_change(fake_workflow):
    assert planned_jobs("demo", cwd=fake_workflow) == NOTHING
    art = read_artifact(fake_workflow / "results/toy/shapes/s1/intake.h5", "intake")
    assert len(art["faces"]) == 80


def test_switching_the_device_reruns_nothing(fake_workflow):
    """The device changes results only in the last bits (nssm.accel): it reaches the stages through the
    environment, so it is neither a param nor part of a job's command."""
    assert planned_jobs("demo", "--config", "device=cpu", cwd=fake_workflow) == NOTHING


def test_cut_slim_parameter_reruns_only_cut_slim_and_downstream(fake_workflow):
    jobs = planned_jobs("demo", "--config", "cut_slim={slim_max_iterations: 7}", cwd=fake_workflow)
    assert set(jobs) == DOWNSTREAM_OF_CUT
    assert jobs["cut_slim"] == 2 and jobs["evaluate"] == 3  # nssm, nssm_distill and nssm_zoomout


def test_intake_parameter_reruns_everything(fake_workflow):
    jobs = planned_jobs("demo", "--config", "intake={close_holes_max_edges: 3}", cwd=fake_workflow)
    assert PER_SHAPE | PER_PAIR - BASELINES | {"cut_slim", "evaluate"} <= set(jobs)


def test_library_change_reruns_the_stages_that_import_it(fake_workflow):
    helper = fake_workflow / "nssm" / "cut_helper_for_test.py"
    original = helper.read_text()
    helper.write_text(original + "VALUE = 2\n")
    try:
        jobs = planned_jobs("demo", cwd=fake_workflow)
        assert set(jobs) == DOWNSTREAM_OF_CUT
    finally:
        helper.write_text(original)
    meshio = fake_workflow / "nssm" / "data" / "meshio.py"
    original = meshio.read_text()
    meshio.write_text(original + "\n# a change intake must see\n")
    try:
        jobs = planned_jobs("demo", cwd=fake_workflow)
        assert jobs["intake"] == 2 and PER_PAIR - BASELINES <= set(jobs)
    finally:
        meshio.write_text(original)
    assert planned_jobs("demo", cwd=fake_workflow) == NOTHING


def test_a_changed_mesh_or_root_reruns_intake(fake_workflow):
    meshes = fake_workflow / "meshes"
    mesh = meshes / "s1.off"
    original, st = mesh.read_bytes(), mesh.stat()
    assert st.st_mtime < (fake_workflow / "results/toy/shapes/s1/intake.h5").stat().st_mtime
    # another mesh under the same name, older than intake.h5 (a restore, `cp -p`): mtime alone misses it
    write_off(mesh, *icosphere(2))
    os.utime(mesh, ns=(st.st_atime_ns, st.st_mtime_ns))
    try:
        jobs = planned_jobs("demo", cwd=fake_workflow)
        assert jobs["intake"] == 1 and PER_PAIR - BASELINES <= set(jobs)
    finally:
        mesh.write_bytes(original)
        os.utime(mesh, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert planned_jobs("demo", cwd=fake_workflow) == NOTHING

    def with_root(root):
        return ["--config", f"datasets={{toy: {{adapter: toy, root: {root}, pairs: meshes/pairs.txt}}}}"]

    copy = fake_workflow / "meshes_copy"  # the same files, times kept, in another folder
    shutil.copytree(meshes, copy)
    empty = fake_workflow / "meshes_empty"  # a root without the meshes
    empty.mkdir()
    try:
        assert planned_jobs("demo", *with_root("meshes_copy"), cwd=fake_workflow)["intake"] == 2
        out = snakemake("-n", "-p", "demo", *with_root("meshes_empty"), cwd=fake_workflow)
        assert out.stdout.count("\nrule intake:") == 2  # planned, not "Nothing to be done": each fails naming its path
        assert f"--mesh {empty / 's1.off'} " in out.stdout and f"--mesh {empty / 's2.off'} " in out.stdout
    finally:
        shutil.rmtree(copy)
        empty.rmdir()
    assert planned_jobs("demo", cwd=fake_workflow) == NOTHING


def test_snakemakes_own_report_holds_the_pair_figures(fake_workflow, tmp_path):
    page = tmp_path / "report.html"
    snakemake("--report", str(page), "demo", cwd=fake_workflow)
    text = page.read_text(errors="replace")
    for name in ("transfer.png", "uv_A.png", "uv_B.png", "cones_cut_A.png", "Colour transfer", "UV layouts"):
        assert name in text, name


def test_stale_temporaries_are_removed_when_the_workflow_starts(fake_workflow):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    pair = fake_workflow / "results/toy/pairs/s1/s2"
    stale, live = pair / f".distill-map.h5.tmp-{dead.pid}", pair / f".align.h5.tmp-{os.getpid()}"
    for path in (stale, live):
        path.write_bytes(b"what a killed writer leaves")
        os.utime(path, (time.time() - 3600,) * 2)
    try:
        out = snakemake("-n", "demo", cwd=fake_workflow)
        assert "removed 1 stale temporary file(s) left by killed stages under results/" in out.stderr
        assert not stale.exists() and live.exists()
        assert "stale temporary" not in snakemake("-n", "demo", cwd=fake_workflow).stderr  # said once, when there were some
    finally:
        live.unlink(missing_ok=True)


def test_a_refused_mesh_is_not_retried(tmp_path):
    """`retries` (the SLURM profile's) resubmits what a retry can fix, not a stage's refusal (exit 2)."""
    copy_workflow(tmp_path, lambda name: FAKE_STAGE.format(extra_import="", figures=FIGURE_FILES))
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    write_off(meshes / "s1.off", *icosphere(1))
    (meshes / "pairs.txt").write_text("s1\tgone\n")
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    config["datasets"] = {"toy": {"adapter": "toy", "root": "meshes", "pairs": "meshes/pairs.txt"}}
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config))
    out = snakemake("--retries", "1", "--keep-going", "results/toy/shapes/s1/intake.h5",
                    "results/toy/shapes/gone/intake.h5", cwd=tmp_path, check=False)
    text = out.stdout + out.stderr
    assert out.returncode != 0 and (tmp_path / "results/toy/shapes/s1/intake.h5").exists()
    assert "not retrying intake (dataset=toy, shape=gone): a retry cannot fix this failure" in text, text[-3000:]
    assert "error: stage intake failed:" in text and "gone.off" in text
    assert "Trying to restart job" not in text


def implemented(stage: str) -> bool:
    return "not_implemented(" not in (REPO / "stages" / f"{stage}.py").read_text()


SHAPE_STAGES = ("intake", "render-views", "vit-features")
PAIR_STAGES = ("align", "lift-matches", "cone-selection", "cut-slim-A", "cut-slim-B", "distill-map", "refine-map",
               "evaluate-nssm")


def test_smoke_run_on_the_toy_pair(tmp_path):
    """The real stages on the bundled toy pair: `demo` end to end.

    Every implemented stage must produce a readable artifact; the first stage that has not landed
    yet must fail loudly and leave no artifact. When every stage is implemented, the run succeeds.
    """
    # the defaults, as `make demo` runs them: a 200-iteration distill-map only got level with h = identity,
    # and refine-map distils a fresh h onto B's new layout (the toy's 2000 iterations; 300 left it at 0.040)
    out = snakemake(*repo_workflow(tmp_path), "demo", "--keep-going", check=False)
    toy = tmp_path / "results" / "toy"
    chain = [(f"shapes/{shape}", stage) for stage in SHAPE_STAGES for shape in ("creature_A", "creature_B")]
    chain += [("pairs/creature_A/creature_B", stage) for stage in PAIR_STAGES]
    blocked = False
    for folder, name in chain:
        stage = name.removesuffix("-A").removesuffix("-B").removesuffix("-nssm")
        artifact_path = toy / folder / f"{name}.h5"
        if blocked:
            assert not artifact_path.exists(), f"{name} ran although an upstream stage is missing"
        elif implemented(stage):
            read_artifact(artifact_path, stage)
        else:
            assert not artifact_path.exists()
            log = (toy / "logs" / folder / f"{name}.log").read_text()
            assert f"stage {stage} is not implemented yet" in log
            blocked = True
    intake = read_artifact(toy / "shapes/creature_A/intake.h5", "intake")
    assert np.isclose(np.ptp(intake["vertices"], axis=0).max(), 1.0)
    pair = toy / "pairs/creature_A/creature_B"
    if (pair / "lift-matches.h5").exists():
        matches = read_artifact(pair / "lift-matches.h5", "lift-matches")
        assert len(matches["src_face"]) > 5000  # measured ~18k on the toy pair
    for side in "AB":
        if (pair / f"cut-slim-{side}.h5").exists():
            cut = read_artifact(pair / f"cut-slim-{side}.h5", "cut-slim")
            uv, F = cut["uv"], cut["faces"]
            e1, e2 = uv[F[:, 1]] - uv[F[:, 0]], uv[F[:, 2]] - uv[F[:, 0]]
            assert (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).min() > 0  # no flipped UV triangle
            assert np.abs(uv).max() <= 1 + 1e-9
            assert np.allclose(uv[cut["corners"]], [[-1, 1], [1, 1], [1, -1], [-1, -1]], atol=1e-9)
    assert (out.returncode == 0) == (not blocked), out.stdout[-2000:]
    if not blocked:
        evaluation = read_artifact(pair / "evaluate-nssm.h5", "evaluate")
        distilled = read_artifact(pair / "evaluate-nssm_distill.h5", "evaluate")
        # refine-map's ZoomOut vertex map is scored too, from the vertex fields (not the dense map)
        assert read_artifact(pair / "evaluate-nssm_zoomout.h5", "evaluate").attrs["method"] == "nssm_zoomout"
        # The distilled and the final map must beat h = identity, the map straight through the two layouts.
        # With B's cut along the matched images of A's (cut_slim.guide_b: matches) the layouts already agree
        # better, so identity scores 0.034 (0.046 with B's own shortest-path cut); distill-map's 2000
        # iterations give 0.029 and the final map 0.018 (at bf9af7d). An untrained h scores exactly the
        # identity's value and fails both.
        untrained = identity_h_accuracy(toy, pair)
        assert distilled.attrs["acc"] < 0.95 * untrained, (distilled.attrs["acc"], untrained)
        assert evaluation.attrs["acc"] < 0.65 * untrained and evaluation.attrs["inv"] < 0.005, (evaluation.attrs, untrained)
        refined = read_artifact(pair / "refine-map.h5", "refine-map")
        assert refined.attrs["refined"] and refined.attrs["n_flipped"] == 0
        # the final check measured how closely h followed its refined correspondences (0.010-0.011 here at 80dcde2)
        assert refined.attrs["final_check"] == "passed" and max(refined.attrs["match_fit_ab"], refined.attrs["match_fit_ba"]) < 0.05
        assert refined.attrs["n_flipped_refined"] == 0 and "n_flipped_distill" not in refined.attrs  # no fold to compare
        assert refined.attrs["rounds"] == refined.attrs["rounds_refined"] == 1  # refine_map.rounds' default
        check_further_rounds(pair, tmp_path, tmp_path / "rounds")
        # the demo also makes the pair's figures and a page, and ends on the summary naming them
        assert (pair / "figures" / "transfer.png").is_file() and (tmp_path / "results/bench/demo.html").is_file()
        summary = out.stdout.split("=== nssm summary ===", 1)[1]
        row = re.search(r"^ +nssm +([\d.]+) +([\d.]+) +([\d.]+) +(\S+)$", summary, re.M)
        assert row and abs(float(row.group(1)) - evaluation.attrs["acc"]) < 1e-3, summary
        assert row.group(4).endswith("creature_A/creature_B/refine-map.h5")
        assert "figures/ transfer.png, transfer_A.ply, transfer_B.ply" in summary
        assert "report: results/bench/demo.html" in summary


def check_further_rounds(pair, workdir, out_dir):
    """refine-map with refine_map.rounds 2 on the demo's artifacts (fewer iterations): round 2 starts ZoomOut from
    round 1's final maps, so its final check measures against exactly what round 1 measured of its own refined
    maps; a round that fails the check leaves round 1's maps bit for bit."""
    from nssm.cli import Context
    from nssm.stages import refine_map

    stored = read_artifact(pair / "refine-map.h5", "refine-map")
    inputs = {role: workdir / entry["path"] for role, entry in json.loads(stored.attrs["inputs_json"]).items()}
    runs = {}
    for rounds in (1, 2):
        params = {**stored.params, "iterations": 300, "rounds": rounds}
        refine_map.run(inputs, out_dir / f"refine-map-{rounds}.h5", params, Context())
        runs[rounds] = read_artifact(out_dir / f"refine-map-{rounds}.h5", "refine-map")
    one, two = runs[1], runs[2]
    check_first_round_fallback(stored, inputs, out_dir, one)
    assert one.attrs["rounds"] == 1 and json.loads(one.attrs["round_checks_json"]) == [one.attrs["final_check"]]
    checks = json.loads(two.attrs["round_checks_json"])
    assert checks[0] == one.attrs["final_check"] and len(checks) == two.attrs["rounds"]
    if one.attrs["final_check"] != "passed":  # nothing to go on from: the same maps as one round
        assert two.attrs["rounds"] == 1 and two.attrs["rounds_refined"] == 0
        return
    assert two.attrs["rounds"] == 2 and two.attrs["iterations"] in (300, 600)
    if checks[1] != "nothing refined":
        assert two.attrs["iterations"] == 600
        assert two.attrs["match_disagreement_distill"] == one.attrs["match_disagreement_refined"]
    kept = "map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary", "h_weights"
    same = all(np.array_equal(one[k], two[k]) for k in kept)
    if checks[1] == "passed":
        assert two.attrs["rounds_refined"] == 2 and not same and two.attrs["refined"]
    else:
        assert two.attrs["rounds_refined"] == 1 and same and two.attrs["refined"]
        assert checks[1] == "nothing refined" or checks[1].endswith("; round 1's maps kept")


def check_first_round_fallback(stored, inputs, out_dir, one):
    """refine_map.fallback_guide_weight: a first round that fails runs once more with the stronger guide (forced
    here by a fit no map meets, so both tries fail and distill-map's maps stay); without it nothing runs again."""
    from nssm.cli import Context
    from nssm.stages import refine_map

    assert one.attrs["first_try"] == "" and one.attrs["guide_weight_used"] == stored.params["guide_weight"]
    params = {**stored.params, "iterations": 100, "rounds": 2, "fallback_guide_weight": 3.0, "final_check_max_fit": 0.0}
    refine_map.run(inputs, out_dir / "refine-map-fallback.h5", params, Context())
    again = read_artifact(out_dir / "refine-map-fallback.h5", "refine-map")
    first, checks = again.attrs["first_try"], json.loads(again.attrs["round_checks_json"])
    assert first.startswith("rejected: ") or first == "nothing refined", first
    assert len(checks) == 1 and (checks[0].startswith("rejected: ") or checks[0] == "nothing refined"), checks
    assert again.attrs["guide_weight_used"] == 3.0 and again.attrs["rounds"] == 1 and not again.attrs["refined"]
    assert again.attrs["iterations"] == 100 * sum(c != "nothing refined" for c in (first, checks[0]))
    assert not list(out_dir.glob("*checkpoint*")), "both tries' checkpoints removed"


def identity_h_accuracy(toy, pair) -> float:
    """Acc of the untrained map (h = identity) through the pair's two layouts: what distillation must beat."""
    from nssm.maps.distill import MapNet, extract_maps, read_cut_side
    from nssm.config import section_defaults
    from nssm.evaluation.evaluate import evaluate_maps, load_ground_truth

    def side(name):
        return read_cut_side(pair / f"cut-slim-{name}.h5")[0]

    a = read_artifact(toy / "shapes/creature_A/intake.h5", "intake")
    b = read_artifact(toy / "shapes/creature_B/intake.h5", "intake")
    maps = extract_maps(MapNet(), side("A"), side("B"), len(a["vertices"]), len(b["vertices"]))
    truth = load_ground_truth("toy", REPO / "data" / "toy", "creature_A", "creature_B", a, b)
    result = evaluate_maps(a["vertices"], a["faces"], b["vertices"], b["faces"], (maps["map_ab_face"], maps["map_ab_bary"]),
                           (maps["map_ba_face"], maps["map_ba_bary"]), truth, {**section_defaults("evaluate"), "curve_steps": 11})
    return result["attrs"]["acc"]


def test_baselines_run_and_are_evaluated_on_the_toy_pair(tmp_path):
    """ZoomOut through the DAG, scored by the real evaluate stage against the toy's dense ground truth."""
    snakemake(*repo_workflow(tmp_path), "baselines", "--config", "baselines=[zoomout]")  # ICP needs the renders: tests/test_baselines_icp.py
    art = read_artifact(tmp_path / "results/toy/pairs/creature_A/creature_B/evaluate-zoomout.h5", "evaluate")
    # measured: Acc 0.018, Bij 0.006, Inv 0.019 (ZoomOut is strong on this smooth, mildly stretched pair)
    assert art.attrs["method"] == "zoomout" and art.attrs["n_gt_rows"] == 2506
    assert 0.0 < art.attrs["acc"] < 0.05 and art.attrs["bij"] < 0.05 and art.attrs["inv"] < 0.1
    assert np.isnan(art.attrs["acc_sym"])  # the toy pair ships no symmetric ground truth
    assert art["curve"][-1] > 0.95 and np.all(np.diff(art["curve"]) >= 0)
