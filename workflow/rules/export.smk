# Export: every pair's final map (map_source(dataset, "nssm"): refine-map's, or distill-map's with
# refine_map.enabled false) in the input files' own numbering, as files a user opens without nssm
# (nssm/maps/export.py): results/<dataset>/pairs/<src>/<tgt>/export/. The `maps` target builds them for the
# pairs of `run`; `all` also builds them for the datasets without ground truth (adapter files), which
# have no evaluations.

EXPORT_DIR = PAIR_DIR + "/export"


def has_ground_truth(dataset):
    """Whether the dataset's adapter has ground truth (so its pairs get evaluate and baseline jobs)."""
    return adapter(config["datasets"][dataset]["adapter"]).has_ground_truth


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
    return f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}/{map_source(wildcards.dataset, 'nssm')[1]}"


rule export_map:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        map=final_map,
        mesh_a=pair_mesh("src"),
        mesh_b=pair_mesh("tgt"),
    output:
        txt_ab=EXPORT_DIR + "/map_A_to_B.txt",
        txt_ba=EXPORT_DIR + "/map_B_to_A.txt",
        vts_ab=EXPORT_DIR + "/map_A_to_B.vts",
        vts_ba=EXPORT_DIR + "/map_B_to_A.vts",
        npz=EXPORT_DIR + "/map.npz",
        readme=EXPORT_DIR + "/README.txt",
    params:
        **stage("export-map"),
        map_stage=lambda wildcards: map_source(wildcards.dataset, "nssm")[0],
        mesh_a=lambda wildcards: pair_mesh_path(wildcards, "src"),
        mesh_b=lambda wildcards: pair_mesh_path(wildcards, "tgt"),
        out_dir=lambda wildcards, output: str(Path(output.npz).parent),
    log:
        LOGS + "/pairs/{src}/{tgt}/export-map.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/export-map.tsv"
    threads: threads_of("export_map")
    resources:
        **resources_of("export_map"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --map {input.map} "
            "--map-stage {params.map_stage} --mesh-a {params.mesh_a} --mesh-b {params.mesh_b} "
            "--out-dir {params.out_dir}",
            out=None
        )


def dataset_exports(dataset):
    """The exported map files of every pair of ``dataset``."""
    return [path for src, tgt in MANIFEST[dataset][0]
            for path in expand(rules.export_map.output, dataset=dataset, src=src, tgt=tgt)]


def all_export_outputs():
    """The exported maps of every pair of the datasets named by `run` (the `maps` target)."""
    return [path for name in run_datasets(config) for path in dataset_exports(name)]


def unevaluated_export_outputs():
    """The exported maps of the datasets of `run` that have no ground truth (what `all` gives them)."""
    return [path for name in run_datasets(config) if not has_ground_truth(name) for path in dataset_exports(name)]
