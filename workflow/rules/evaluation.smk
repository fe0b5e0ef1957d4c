# Baselines and evaluation. Every method's map is scored by the same evaluate stage.

# method -> (stage that writes its dense maps, artifact file name in the pair folder)
MAP_SOURCES = {"nssm": ("distill-map", "distill-map.h5"), "zoomout": ("baseline-zoomout", "baseline-zoomout.h5")}


wildcard_constraints:
    method="|".join(MAP_SOURCES),


rule baseline_zoomout:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
    output:
        artifact=PAIR_DIR + "/baseline-zoomout.h5",
    params:
        code=code("baseline-zoomout"),
        script=stage_script("baseline-zoomout"),
    log:
        LOGS + "/pairs/{src}/{tgt}/baseline-zoomout.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/baseline-zoomout.tsv"
    threads: 1
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b}"
        " --out {output.artifact} --threads {threads} > {log} 2>&1"


def get_map(wildcards):
    return f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}/{MAP_SOURCES[wildcards.method][1]}"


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
        map_stage=lambda wildcards: MAP_SOURCES[wildcards.method][0],
        adapter=lambda wildcards: config["datasets"][wildcards.dataset]["adapter"],
        root=lambda wildcards: str(dataset_root(wildcards.dataset)),
    log:
        LOGS + "/pairs/{src}/{tgt}/evaluate-{method}.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/evaluate-{method}.tsv"
    threads: 1
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --map {input.map}"
        " --map-stage {params.map_stage} --adapter {params.adapter} --dataset-root {params.root}"
        " --src {wildcards.src} --tgt {wildcards.tgt} --out {output.artifact} {params.flags}"
        " --threads {threads} > {log} 2>&1"
