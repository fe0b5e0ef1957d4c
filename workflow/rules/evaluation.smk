# Baselines and evaluation. Every method's map is scored by the same evaluate stage.

# method -> (stage that writes its dense maps, artifact file name in the pair folder). nssm is our final
# map: refine-map's where refine_map.enabled (the default), else distill-map's; nssm_distill is
# distill-map's map before the refinement (only where refine-map runs).
MAP_SOURCES = {
    "nssm": ("refine-map", "refine-map.h5"),
    "nssm_distill": ("distill-map", "distill-map.h5"),
    "zoomout": ("baseline-zoomout", "baseline-zoomout.h5"),
    "zoomout_paper": ("baseline-zoomout", "baseline-zoomout_paper.h5"),
    "icp": ("baseline-icp", "baseline-icp.h5"),
    "bim": ("baseline-bim", "baseline-bim.h5"),
}


def refine_enabled(dataset):
    return stage_params(config, "refine_map", dataset)["enabled"]


def map_source(dataset, method):
    if method == "nssm" and not refine_enabled(dataset):
        return MAP_SOURCES["nssm_distill"]
    return MAP_SOURCES[method]


def our_methods(dataset):
    return ["nssm", "nssm_distill"] if refine_enabled(dataset) else ["nssm"]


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
    method="|".join(MAP_SOURCES),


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
        code=code("baseline-zoomout"),
        script=stage_script("baseline-zoomout"),
        preset=lambda wildcards: ZOOMOUT_PRESET[wildcards.variant],
    log:
        LOGS + "/pairs/{src}/{tgt}/baseline-zoomout{variant}.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/baseline-zoomout{variant}.tsv"
    threads: threads_of("baseline_zoomout")
    resources:
        **resources_of("baseline_zoomout"),
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --preset {params.preset}"
        " --out {output.artifact} --threads {threads} > {log} 2>&1"


rule baseline_icp:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        align=PAIR_DIR + "/align.h5",
    output:
        artifact=PAIR_DIR + "/baseline-icp.h5",
    params:
        flags=flags("baseline_icp"),
        code=code("baseline-icp"),
        script=stage_script("baseline-icp"),
    log:
        LOGS + "/pairs/{src}/{tgt}/baseline-icp.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/baseline-icp.tsv"
    threads: threads_of("baseline_icp")
    resources:
        **resources_of("baseline_icp"),
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --align {input.align}"
        " --out {output.artifact} {params.flags} --threads {threads} > {log} 2>&1"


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
        code=code("baseline-bim"),
        script=stage_script("baseline-bim"),
    log:
        LOGS + "/pairs/{src}/{tgt}/baseline-bim.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/baseline-bim.tsv"
    threads: threads_of("baseline_bim")
    resources:
        **resources_of("baseline_bim"),
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --archive {input.archive}"
        " --src {wildcards.src} --tgt {wildcards.tgt} --out {output.artifact} --threads {threads} > {log} 2>&1"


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
        flags=flags("evaluate"),
        code=code("evaluate"),
        script=stage_script("evaluate"),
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
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --map {input.map}"
        " --map-stage {params.map_stage} --adapter {params.adapter} --dataset-root {params.root}"
        " --src {wildcards.src} --tgt {wildcards.tgt} --method {wildcards.method} --out {output.artifact} {params.flags}"
        " --threads {threads} > {log} 2>&1"
