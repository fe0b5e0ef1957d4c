# Neural surfaces of both sides, then the distilled seamless map.


rule overfit_fA:
    input:
        cut=PAIR_DIR + "/cut-slim-A.h5",
    output:
        artifact=PAIR_DIR + "/overfit-fA.h5",
    params:
        flags=flags("overfit"),
        code=code("overfit-fA"),
        script=stage_script("overfit-fA"),
    log:
        LOGS + "/pairs/{src}/{tgt}/overfit-fA.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/overfit-fA.tsv"
    threads: threads_of("overfit_fA")
    resources:
        **resources_of("overfit_fA"),
    shell:
        "{PYTHON} {params.script} --cut {input.cut} --out {output.artifact} {params.flags} --threads {threads} > {log} 2>&1"


rule overfit_fB:
    input:
        cut=PAIR_DIR + "/cut-slim-B.h5",
    output:
        artifact=PAIR_DIR + "/overfit-fB.h5",
    params:
        flags=flags("overfit"),
        code=code("overfit-fB"),
        script=stage_script("overfit-fB"),
    log:
        LOGS + "/pairs/{src}/{tgt}/overfit-fB.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/overfit-fB.tsv"
    threads: threads_of("overfit_fB")
    resources:
        **resources_of("overfit_fB"),
    shell:
        "{PYTHON} {params.script} --cut {input.cut} --out {output.artifact} {params.flags} --threads {threads} > {log} 2>&1"


def neural_surfaces(wildcards):
    """overfit-fA/fB are inputs only when distill_map.surface is neural."""
    if stage_params(config, "distill_map", wildcards.dataset)["surface"] != "neural":
        return []
    base = f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}"
    return [f"{base}/overfit-fA.h5", f"{base}/overfit-fB.h5"]


rule distill_map:
    input:
        cut_a=PAIR_DIR + "/cut-slim-A.h5",
        cut_b=PAIR_DIR + "/cut-slim-B.h5",
        matches=rules.lift_matches.output.artifact,
        surfaces=neural_surfaces,
    output:
        artifact=PAIR_DIR + "/distill-map.h5",
    params:
        flags=flags("distill_map"),
        code=code("distill-map"),
        script=stage_script("distill-map"),
        surface_args=lambda wildcards, input: (
            f"--surface-a {input.surfaces[0]} --surface-b {input.surfaces[1]}" if input.surfaces else ""
        ),
    log:
        LOGS + "/pairs/{src}/{tgt}/distill-map.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/distill-map.tsv"
    threads: threads_of("distill_map")
    resources:
        **resources_of("distill_map"),
    shell:
        "{PYTHON} {params.script} --cut-a {input.cut_a} --cut-b {input.cut_b} --matches {input.matches}"
        " {params.surface_args} --out {output.artifact} {params.flags} --threads {threads} > {log} 2>&1"
