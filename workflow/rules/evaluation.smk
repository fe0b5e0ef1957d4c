rule evaluate:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        map=rules.distill_map.output.artifact,
        ground_truth=get_ground_truth,
    output:
        artifact=PAIR_DIR + "/evaluate.h5",
    params:
        flags=flags("evaluate"),
        code=code("evaluate"),
        script=stage_script("evaluate"),
        adapter=lambda wildcards: config["datasets"][wildcards.dataset]["adapter"],
        root=lambda wildcards: str(dataset_root(wildcards.dataset)),
    log:
        LOGS + "/pairs/{src}/{tgt}/evaluate.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/evaluate.tsv"
    threads: 1
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --map {input.map}"
        " --adapter {params.adapter} --dataset-root {params.root} --src {wildcards.src} --tgt {wildcards.tgt}"
        " --out {output.artifact} {params.flags} --threads {threads} > {log} 2>&1"
