# The only place with Python helpers: config validation, the pair/shape manifest, wildcard
# constraints, input functions and target lists. The rules themselves stay declarative.

import os
import sys
import time
from pathlib import Path

REPO = Path(workflow.main_snakefile).resolve().parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from snakemake.exceptions import WorkflowError
from snakemake.jobs import GroupJob as _SnakemakeGroupJob, Job as _SnakemakeJob

from nssm import catalog
from nssm.artifact import damage, file_sha256, remove_stale_temporaries
from nssm.baselines.bim import bim_maps_path, dataset_baselines, stored_result_baselines
from nssm.config import config_warnings, run_datasets, stage_params, to_flags, validate_config
from nssm.data.datasets import adapter, orientation_references, read_pairs
from nssm.errors import NssmError
from nssm.provenance import code_fingerprint
from nssm.resources import load_table, rule_resources
from nssm import retry

try:
    _resolved = validate_config(dict(config))
except NssmError as _exc:
    raise WorkflowError(str(_exc))
config.clear()
config.update(_resolved)
for _warning in config_warnings(config):
    print(f"warning: {_warning}", file=sys.stderr)
# The device reaches the stages through the environment, not their command line: Snakemake reruns a job whose
# shell command changed (the code trigger), and the device changes results only in the last bits (nssm.accel).
os.environ.update(NSSM_DEVICE=config["device"])

PYTHON = sys.executable
STAGES = REPO / "stages"
# The software every stage rule runs with under `--sdm conda` (it defers to envs/requirements.txt; `make setup`
# installs the same into .venv, which is how the tests and CI run the stages).
CONDA_ENV = str(REPO / "envs" / "environment.yaml")
RES = config["results"]
SHAPE_DIR = f"{RES}/{{dataset}}/shapes/{{shape}}"
PAIR_DIR = f"{RES}/{{dataset}}/pairs/{{src}}/{{tgt}}"
LOGS = f"{RES}/{{dataset}}/logs"


# Threads, memory and wall time per rule: workflow/resources.yaml (measured, docs/resources.md) <
# config `resources` < a dataset's `overrides.resources`; a profile's set-threads/set-resources win.
# A new rule gets an entry in workflow/resources.yaml and the two lines
#     threads: threads_of("my_rule")
#     resources: **resources_of("my_rule")
try:
    RESOURCES = load_table()
except NssmError as _exc:
    raise WorkflowError(str(_exc))


# Retries (the SLURM profile's `retries: 1`) only for failures a retry can fix. Snakemake 9.27 has no
# per-exit-code retry, so the job's stage log decides: a stage that refused its input (exit 2, "error:
# stage X failed: ...") or is not implemented (exit 3) is not resubmitted, with a line saying so;
# a job killed for memory or time, a lost node or a traceback is retried with more (resources_of). A group
# job (the SLURM profile: one per shape or pair) is not resubmitted when one of its jobs failed for good.
# nssm/retry.py says why this is not done from resources_of. A log older than this run (less 30 s
# of clock skew between hosts) is an earlier run's and does not count.
if not retry.install(_SnakemakeJob, time.time() - 30, group_class=_SnakemakeGroupJob):
    print("warning: this Snakemake cannot be told which failures not to retry: every failed job is retried",
          file=sys.stderr)


def threads_of(rule):
    return rule_resources(RESOURCES, config, rule)["threads"]


def resources_of(rule):
    """mem_mb and runtime (minutes) of a rule for its dataset, times the attempt (a retry gets more;
    permanent failures are not retried, see retry.install above)."""

    def get(key):
        def value(wildcards, attempt):
            return rule_resources(RESOURCES, config, rule, getattr(wildcards, "dataset", None))[key] * attempt

        return value

    return {"mem_mb": get("mem_mb"), "runtime": get("runtime")}


def _repo_path(path):
    path = Path(path)
    return path if path.is_absolute() else REPO / path


def _manifest():
    """dataset -> (pairs, shapes) for every dataset named by `run` and the toy dataset."""
    names = set(run_datasets(config))
    if "toy" in config["datasets"]:
        names.add("toy")
    manifest = {}
    for name in sorted(names):
        entry = config["datasets"][name]
        try:
            pairs = read_pairs(_repo_path(entry["pairs"]), entry["limit"])
        except NssmError as exc:
            raise WorkflowError(f"dataset '{name}': {exc}")
        shapes = sorted({shape for pair in pairs for shape in pair})
        manifest[name] = (pairs, shapes)
    return manifest


MANIFEST = _manifest()


def _quarantine_damaged_artifacts():
    """Move truncated or interrupted artifacts aside (<name>.corrupt) so that the DAG recomputes them.

    Snakemake judges an output by its existence and times only, so a damaged file (disk full, a
    copy cut short) would count as done and fail every stage reading it. Runs in the main
    process only (not again inside each cluster job); also on a dry run, so -n shows the rerun.
    """
    if not workflow.is_main_process:
        return
    for name in MANIFEST:
        base = Path(RES) / name
        for kind in ("shapes", "pairs"):
            for path in (base / kind).rglob("*.h5") if (base / kind).is_dir() else ():
                try:
                    reason = damage(path)
                except OSError:  # gone meanwhile (another run replaced it)
                    continue
                if reason:
                    path.replace(path.with_name(f"{path.name}.corrupt"))
                    print(f"warning: {path}: {reason}; moved to {path.name}.corrupt, it will be recomputed",
                          file=sys.stderr)


_quarantine_damaged_artifacts()


def _remove_stale_temporaries():
    """Delete the hidden `.X.h5.tmp-PID` files and `X.checkpoint.tmpPID` files that killed stages left
    under the results folder (their writer's PID is gone from this host and they are older than 10
    minutes: nssm.artifact.remove_stale_temporaries). Main process only, like the quarantine above."""
    if not workflow.is_main_process or not Path(RES).is_dir():
        return
    removed = remove_stale_temporaries(RES)
    if removed:
        print(f"removed {len(removed)} stale temporary file(s) left by killed stages under {RES}/", file=sys.stderr)


_remove_stale_temporaries()


wildcard_constraints:
    dataset="|".join(MANIFEST) or "none",
    shape="[^/]+",
    src="[^/]+",
    tgt="[^/]+",
    side="A|B",


def stage_script(stage):
    return str(STAGES / f"{stage}.py")


def code(stage):
    """Hash of the stage script and the library modules it imports: a param, so edits rerun it."""
    return code_fingerprint(stage_script(stage))


def flags(section):
    """The stage section's resolved parameters as CLI flags, per dataset (overrides applied)."""
    return lambda wildcards: to_flags(stage_params(config, section, wildcards.dataset))


def stage(stage_id):
    """The params of every stage's rule: the stage's script, its code fingerprint (an edit reruns it) and
    its config section's parameters as flags (none for a stage without a section, e.g. baseline-zoomout)."""
    section = catalog.STAGE_BY_ID[stage_id].module
    return {"python": PYTHON, "script": stage_script(stage_id), "code": code(stage_id),
            "flags": flags(section) if section in config else ""}


def stage_shell(args, out="--out {output.artifact}"):
    """The command of every stage rule: its script with the rule's files and options (``args``), the output,
    the parameters, the thread budget; stdout and stderr to the job's log, and the console kept as file
    descriptor 3 for the stage's status lines and its error line (nssm.progress)."""
    return " ".join(filter(None, ("NSSM_CONSOLE_FD=3 NSSM_LOG={log} {params.python} {params.script}", args, out,
                                  "{params.flags} --threads {threads} 3>&2 > {log} 2>&1")))


def dataset_root(dataset):
    return _repo_path(config["datasets"][dataset]["root"])


def mesh_path(wildcards):
    entry = config["datasets"][wildcards.dataset]
    return str(adapter(entry["adapter"]).mesh_path(dataset_root(wildcards.dataset), wildcards.shape))


def get_mesh(wildcards):
    """The mesh as intake's input; nothing when the file is missing, so that intake still runs and
    fails for that shape alone, naming the path in its log, instead of Snakemake refusing the batch."""
    path = mesh_path(wildcards)
    return path if Path(path).exists() else []


_MESH_SHA256 = {}


def mesh_checksum(wildcards):
    """The mesh file's sha256, a param of intake beside its path (params.mesh): Snakemake reruns a job
    when a param changes, so a different file under the same name reruns intake even when it is older
    than intake.h5 (a restore, `cp -p`, another root's copy), which the mtime trigger misses; a changed
    root changes the path. "missing" without a file: intake still runs and fails naming the path.
    Hashed once per file and process (cached by path, size and mtime): FAUST_r's 50 meshes (23 MB) in 0.1 s."""
    path = mesh_path(wildcards)
    try:
        st = Path(path).stat()
    except OSError:
        return "missing"
    key = (path, st.st_size, st.st_mtime_ns)
    if key not in _MESH_SHA256:
        _MESH_SHA256[key] = file_sha256(path)
    return _MESH_SHA256[key]


_ORIENTATION_REFERENCES = {}


def orientation_reference(wildcards):
    """intake.up_axis match: the intake artifact of the shape this one stands like (orientation_references,
    from the dataset's whole pair list, whatever its limit); nothing for other up axes and for each group's
    first shape."""
    dataset = wildcards.dataset
    if stage_params(config, "intake", dataset)["up_axis"] != "match":
        return {}
    if dataset not in _ORIENTATION_REFERENCES:
        try:
            pairs = read_pairs(_repo_path(config["datasets"][dataset]["pairs"]))
        except NssmError as exc:
            raise WorkflowError(f"dataset '{dataset}': {exc}")
        _ORIENTATION_REFERENCES[dataset] = orientation_references(pairs)
    reference = _ORIENTATION_REFERENCES[dataset].get(wildcards.shape)
    return {"reference": f"{RES}/{dataset}/shapes/{reference}/intake.h5"} if reference else {}


def orientation_reference_args(wildcards, input):
    return f"--reference {input.reference}" if "reference" in input.keys() else ""


def shape_file(stage, which):
    """Input function: the per-shape artifact of the pair's source ('src') or target ('tgt')."""

    def get(wildcards):
        shape = getattr(wildcards, which)
        return f"{RES}/{wildcards.dataset}/shapes/{shape}/{stage}.h5"

    return get


def for_side(pattern, side):
    """An upstream per-side output (``rules.cut_slim.output.artifact``: ``.../cut-slim-{side}.h5``) for one side."""
    return str(pattern).replace("{side}", side)


def side_shape_file(stage):
    """Input function for per-side rules: side A is the pair's source, side B its target."""

    def get(wildcards):
        shape = wildcards.src if wildcards.side == "A" else wildcards.tgt
        return f"{RES}/{wildcards.dataset}/shapes/{shape}/{stage}.h5"

    return get


def get_ground_truth(wildcards):
    entry = config["datasets"][wildcards.dataset]
    paths = adapter(entry["adapter"]).ground_truth_paths(dataset_root(wildcards.dataset), wildcards.src, wildcards.tgt)
    return [str(p) for p in paths]


def pair_outputs(dataset, stage):
    if dataset not in MANIFEST:
        raise WorkflowError(f"dataset '{dataset}' is not configured")
    pairs = MANIFEST[dataset][0]
    return [f"{RES}/{dataset}/pairs/{src}/{tgt}/{stage}.h5" for src, tgt in pairs]


def all_pair_outputs(stage):
    return [path for name in run_datasets(config) for path in pair_outputs(name, stage)]


def all_shape_outputs(stage):
    return [
        f"{RES}/{name}/shapes/{shape}/{stage}.h5" for name in run_datasets(config) for shape in MANIFEST[name][1]
    ]


# Input functions of the pair rules (which files a job reads, depending on the config).


def get_bim_archive(wildcards):
    entry = config["datasets"][wildcards.dataset]
    return str(bim_maps_path(entry["adapter"], dataset_root(wildcards.dataset)))


def pair_map_file(wildcards, method):
    """The artifact holding ``method``'s dense maps for the pair (catalog.method_source, via map_source)."""
    return f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}/{map_source(wildcards.dataset, method)[1]}"


def get_map(wildcards):
    return pair_map_file(wildcards, wildcards.method)


def pair_mesh_path(wildcards, which):
    """The input mesh file of the pair's source ('src') or target ('tgt'), as intake reads it."""
    entry = config["datasets"][wildcards.dataset]
    return str(adapter(entry["adapter"]).mesh_path(dataset_root(wildcards.dataset), getattr(wildcards, which)))


def pair_mesh(which):
    """Input function: pair_mesh_path, or nothing when the file is missing (intake fails and names it)."""

    def get(wildcards):
        path = pair_mesh_path(wildcards, which)
        return path if Path(path).exists() else []

    return get


def final_map(wildcards):
    """The pair's final map (method nssm: refine-map's, or distill-map's with the refinement off)."""
    return pair_map_file(wildcards, "nssm")


def neural_surfaces(wildcards):
    """overfit-fB is an input only with distill_map.surface neural; overfit-fA too when the smoothness
    acts on the surface-to-surface map (neural_smoothness: surface_map)."""
    p = stage_params(config, "distill_map", wildcards.dataset)
    if p["surface"] != "neural":
        return {}
    base = f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}"
    out = {"surface_b": f"{base}/overfit-fB.h5"}
    if p["neural_smoothness"] == "surface_map":
        out["surface_a"] = f"{base}/overfit-fA.h5"
    return out


def surface_args(wildcards, input):
    return " ".join(f"--{key.replace('_', '-')} {input[key]}" for key in ("surface_a", "surface_b") if key in input.keys())


def cut_guide_inputs(wildcards):
    """B's cut follows the images of A's under the fuzzy matches (cut_slim.guide_b: matches): side B then
    reads A's intake and the matches too."""
    if wildcards.side != "B" or stage_params(config, "cut_slim", wildcards.dataset)["guide_b"] != "matches":
        return {}
    matches = rules.lift_matches.output.artifact.format(dataset=wildcards.dataset, src=wildcards.src, tgt=wildcards.tgt)
    return {"intake_a": shape_file("intake", "src")(wildcards), "matches": matches}


def cone_landmark_inputs(wildcards):
    """Both shapes' vit-features, for cones at their body landmarks (cone_selection.landmark_cones)."""
    if not stage_params(config, "cone_selection", wildcards.dataset)["landmark_cones"]:
        return {}
    return {"features_a": shape_file("vit-features", "src")(wildcards),
            "features_b": shape_file("vit-features", "tgt")(wildcards)}


def refine_optional_inputs(wildcards):
    """The neural surfaces (neural_surfaces), and both shapes' vit-features only for the landmark descriptors of
    refine-map's ZoomOut (refine_map.landmark_weight above 0): at 0 refine-map neither reads them nor reruns when
    they change."""
    out = neural_surfaces(wildcards)
    if stage_params(config, "refine_map", wildcards.dataset)["landmark_weight"] > 0:
        out.update({"features_a": shape_file("vit-features", "src")(wildcards),
                    "features_b": shape_file("vit-features", "tgt")(wildcards)})
    return out


def features_args(wildcards, input):
    return " ".join(f"--{key.replace('_', '-')} {input[key]}" for key in ("features_a", "features_b")
                    if key in input.keys())


def cut_guide_args(wildcards, input):
    return " ".join(f"--{key.replace('_', '-')} {input[key]}" for key in ("intake_a", "matches") if key in input.keys())
