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
        map=final_map,
    output:
        # report(): the PNGs also appear in Snakemake's own report (snakemake --report, README), by pair
        cones_cut_a=report(f"{FIGURES_DIR}/cones_cut_A.png", caption="../report/cones_cut.rst", category="Cones and cut",
                           subcategory="{dataset} {src} -> {tgt}", labels={"pair": "{src} -> {tgt}", "side": "A"}),
        cones_cut_b=report(f"{FIGURES_DIR}/cones_cut_B.png", caption="../report/cones_cut.rst", category="Cones and cut",
                           subcategory="{dataset} {src} -> {tgt}", labels={"pair": "{src} -> {tgt}", "side": "B"}),
        uv_a=report(f"{FIGURES_DIR}/uv_A.png", caption="../report/uv.rst", category="UV layouts",
                    subcategory="{dataset} {src} -> {tgt}", labels={"pair": "{src} -> {tgt}", "side": "A"}),
        uv_b=report(f"{FIGURES_DIR}/uv_B.png", caption="../report/uv.rst", category="UV layouts",
                    subcategory="{dataset} {src} -> {tgt}", labels={"pair": "{src} -> {tgt}", "side": "B"}),
        transfer=report(f"{FIGURES_DIR}/transfer.png", caption="../report/transfer.rst", category="Colour transfer",
                        subcategory="{dataset} {src} -> {tgt}", labels={"pair": "{src} -> {tgt}"}),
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
