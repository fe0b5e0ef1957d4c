# Baselines and evaluation. Every method's map is scored by the same evaluate stage.

# The methods (ours and the baselines), the stage that writes each one's dense maps and its file:
# nssm.catalog.METHODS. nssm is our final map: refine-map's where refine_map.enabled (the default),
# else distill-map's; nssm_distill is distill-map's map before the refinement, nssm_zoomout refine-map's
# ZoomOut vertex map (evaluate reads the fields the catalog names).


wildcard_constraints:
    method="|".join(catalog.METHOD_BY_NAME),


import re

# zoomout: pyFM's README quick start; zoomout_unit: the same at unit areas; zoomout_paper: as the NSSM paper ran it.
# The method name is the file name: baseline-zoomout.h5, baseline-zoomout_unit.h5, baseline-zoomout_paper.h5.
from nssm.baselines.zoomout import ZOOMOUT_METHODS


rule baseline_zoomout:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
    output:
        artifact=f"{PAIR_DIR}/baseline-zoomout{{variant}}.h5",
    wildcard_constraints:
        # the suffixes of ZOOMOUT_METHODS' names, so a preset added there gets its rule without an edit here
        variant="|".join(re.escape(m[len("zoomout"):]) for m in ZOOMOUT_METHODS),
    params:
        **stage("baseline-zoomout"),
        preset=lambda wildcards: ZOOMOUT_METHODS[f"zoomout{wildcards.variant}"],
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/baseline-zoomout{{variant}}.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/baseline-zoomout{{variant}}.tsv"
    conda:
        CONDA_ENV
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
        artifact=f"{PAIR_DIR}/baseline-icp.h5",
    params:
        **stage("baseline-icp"),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/baseline-icp.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/baseline-icp.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("baseline_icp")
    resources:
        **resources_of("baseline_icp"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --align {input.align}"
        )


rule baseline_bim:
    # Only requested for datasets whose adapter ships BIM's dense maps (dataset_methods).
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        archive=get_bim_archive,
    output:
        artifact=f"{PAIR_DIR}/baseline-bim.h5",
    params:
        **stage("baseline-bim"),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/baseline-bim.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/baseline-bim.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("baseline_bim")
    resources:
        **resources_of("baseline_bim"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --archive {input.archive} "
            "--src {wildcards.src} --tgt {wildcards.tgt}"
        )


rule evaluate:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        map=get_map,
        ground_truth=get_ground_truth,
    output:
        artifact=f"{PAIR_DIR}/evaluate-{{method}}.h5",
    params:
        **stage("evaluate"),
        map_stage=lambda wildcards: map_source(wildcards.dataset, wildcards.method)[0],
        adapter=lambda wildcards: config["datasets"][wildcards.dataset]["adapter"],
        root=lambda wildcards: str(dataset_root(wildcards.dataset)),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/evaluate-{{method}}.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/evaluate-{{method}}.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("evaluate")
    resources:
        **resources_of("evaluate"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --map {input.map} "
            "--map-stage {params.map_stage} --adapter {params.adapter} --dataset-root {params.root} "
            "--src {wildcards.src} --tgt {wildcards.tgt} --method {wildcards.method}"
        )
