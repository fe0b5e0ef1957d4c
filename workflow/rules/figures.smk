# Reporting: per-pair diagnostic figures (cones and cut on a render, UV layouts, colour transfer).
# Not part of `all`; the `figures` target in the Snakefile builds them for every pair of `run`.

FIGURES_DIR = PAIR_DIR + "/figures"


def all_pair_figures():
    """Every figure file of every pair of the datasets named by `run` (the `figures` target)."""
    return [
        path
        for name in run_datasets(config)
        for src, tgt in MANIFEST[name][0]
        for path in expand(rules.pair_figures.output, dataset=name, src=src, tgt=tgt)
    ]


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
        cones_cut_a=FIGURES_DIR + "/cones_cut_A.png",
        cones_cut_b=FIGURES_DIR + "/cones_cut_B.png",
        uv_a=FIGURES_DIR + "/uv_A.png",
        uv_b=FIGURES_DIR + "/uv_B.png",
        transfer=FIGURES_DIR + "/transfer.png",
        transfer_a=FIGURES_DIR + "/transfer_A.ply",
        transfer_b=FIGURES_DIR + "/transfer_B.ply",
    params:
        **stage("pair-figures"),
        out_dir=lambda wildcards, output: str(Path(output.transfer).parent),
    log:
        LOGS + "/pairs/{src}/{tgt}/figures.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/figures.tsv"
    threads: threads_of("pair_figures")
    resources:
        **resources_of("pair_figures"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --cones {input.cones} "
            "--cut-a {input.cut_a} --cut-b {input.cut_b} --map {input.map} --out-dir {params.out_dir}",
            out=None
        )
