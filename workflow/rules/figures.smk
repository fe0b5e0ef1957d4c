# Reporting: per-pair diagnostic figures (cones and cut on a render, UV layouts, colour transfer).
# Not part of `all`; the `figures` target (targets.smk) builds them for every pair of `run`.

FIGURES_DIR = f"{PAIR_DIR}/figures"


rule pair_figures:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        cones=rules.cone_selection.output.artifact,
        cut_a=for_side(rules.cut_slim.output.artifact, "A"),
        cut_b=for_side(rules.cut_slim.output.artifact, "B"),
        map=lambda wildcards: f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}/"
        + map_source(wildcards.dataset, "nssm")[1],
    output:
        cones_cut_a=f"{FIGURES_DIR}/cones_cut_A.png",
        cones_cut_b=f"{FIGURES_DIR}/cones_cut_B.png",
        uv_a=f"{FIGURES_DIR}/uv_A.png",
        uv_b=f"{FIGURES_DIR}/uv_B.png",
        transfer=f"{FIGURES_DIR}/transfer.png",
        transfer_a=f"{FIGURES_DIR}/transfer_A.ply",
        transfer_b=f"{FIGURES_DIR}/transfer_B.ply",
    params:
        **stage("pair-figures"),
        out_dir=lambda wildcards, output: str(Path(output.transfer).parent),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/figures.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/figures.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("pair_figures")
    resources:
        **resources_of("pair_figures"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --cones {input.cones} "
            "--cut-a {input.cut_a} --cut-b {input.cut_b} --map {input.map} --out-dir {params.out_dir}",
            out=None
        )
