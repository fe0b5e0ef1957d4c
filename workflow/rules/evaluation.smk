# Baselines and evaluation. Every method's map is scored by the same evaluate stage.

# The methods (ours and the baselines), the stage that writes each one's dense maps and its file:
# nssm.catalog.METHODS. nssm is our final map: refine-map's where refine_map.enabled (the default),
# else distill-map's; nssm_distill is distill-map's map before the refinement, nssm_zoomout refine-map's
# ZoomOut vertex map (evaluate reads the fields the catalog names).


def refine_enabled(dataset):
    return catalog.refine_enabled(config, dataset)


def map_source(dataset, method):
    """(stage that wrote the method's dense maps, its file name in the pair folder)."""
    m = catalog.method_source(method, refine_enabled(dataset))
    return m.map_stage, m.map_file


def our_methods(dataset):
    return catalog.our_methods(refine_enabled(dataset))


def dataset_methods(dataset):
    """Our methods and the configured baselines the DAG computes for this dataset (bim only where it is stored)."""
    return our_methods(dataset) + dataset_baselines(config["datasets"][dataset]["adapter"], config["baselines"])


def report_methods(dataset):
    """dataset_methods plus the baselines shown from stored results only (SHREC'07's BIM errors)."""
    entry = config["datasets"][dataset]
    return dataset_methods(dataset) + stored_result_baselines(entry["adapter"], config["baselines"])


def all_baseline_outputs():
    """The baselines' evaluate artifacts of every pair of the datasets named by `run` (none for a dataset
    without ground truth: adapter files)."""
    return [
        path
        for name in run_datasets(config)
        if adapter(config["datasets"][name]["adapter"]).has_ground_truth
        for method in dataset_baselines(config["datasets"][name]["adapter"], config["baselines"])
        for path in pair_outputs(name, f"evaluate-{method}")
    ]


def all_our_outputs():
    """Our evaluate artifacts (final map, and the map before refinement where refine-map runs); none for a
    dataset without ground truth (adapter files: `all` exports its maps instead, workflow/rules/export.smk)."""
    return [path for name in run_datasets(config)
            if adapter(config["datasets"][name]["adapter"]).has_ground_truth
            for method in our_methods(name)
            for path in pair_outputs(name, f"evaluate-{method}")]


wildcard_constraints:
    method="|".join(catalog.METHOD_BY_NAME),


# zoomout: pyFM's README quick start (the strongest setting); zoomout_paper: as the NSSM paper ran it.
# The method name is the file suffix: baseline-zoomout.h5, baseline-zoomout_paper.h5.
ZOOMOUT_PRESET = {"": "readme", "_paper": "paper"}


rule baseline_zoomout:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
    output:
        artifact=PAIR_DIR + "/baseline-zoomout{variant}.h5",
    wildcard_constraints:
        variant="|_paper",
    params:
        **stage("baseline-zoomout"),
        preset=lambda wildcards: ZOOMOUT_PRESET[wildcards.variant],
    log:
        LOGS + "/pairs/{src}/{tgt}/baseline-zoomout{variant}.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/baseline-zoomout{variant}.tsv"
    threads: threads_of("baseline_zoomout")
    resources:
        **resources_of("baseline_zoomout"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --preset {params.preset}"
        )


rule baseline_icp:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        align=rules.align.output.artifact,
    output:
        artifact=PAIR_DIR + "/baseline-icp.h5",
    params:
        **stage("baseline-icp"),
    log:
        LOGS + "/pairs/{src}/{tgt}/baseline-icp.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/baseline-icp.tsv"
    threads: threads_of("baseline_icp")
    resources:
        **resources_of("baseline_icp"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --align {input.align}"
        )


def get_bim_archive(wildcards):
    entry = config["datasets"][wildcards.dataset]
    return str(bim_maps_path(entry["adapter"], dataset_root(wildcards.dataset)))


rule baseline_bim:
    # Only requested for datasets whose adapter ships BIM's dense maps (dataset_methods).
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        archive=get_bim_archive,
    output:
        artifact=PAIR_DIR + "/baseline-bim.h5",
    params:
        **stage("baseline-bim"),
    log:
        LOGS + "/pairs/{src}/{tgt}/baseline-bim.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/baseline-bim.tsv"
    threads: threads_of("baseline_bim")
    resources:
        **resources_of("baseline_bim"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --archive {input.archive} "
            "--src {wildcards.src} --tgt {wildcards.tgt}"
        )


def get_map(wildcards):
    return f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}/{map_source(wildcards.dataset, wildcards.method)[1]}"


rule evaluate:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        map=get_map,
        ground_truth=get_ground_truth,
    output:
        artifact=PAIR_DIR + "/evaluate-{method}.h5",
    params:
        **stage("evaluate"),
        map_stage=lambda wildcards: map_source(wildcards.dataset, wildcards.method)[0],
        adapter=lambda wildcards: config["datasets"][wildcards.dataset]["adapter"],
        root=lambda wildcards: str(dataset_root(wildcards.dataset)),
    log:
        LOGS + "/pairs/{src}/{tgt}/evaluate-{method}.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/evaluate-{method}.tsv"
    threads: threads_of("evaluate")
    resources:
        **resources_of("evaluate"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --map {input.map} "
            "--map-stage {params.map_stage} --adapter {params.adapter} --dataset-root {params.root} "
            "--src {wildcards.src} --tgt {wildcards.tgt} --method {wildcards.method}"
        )
