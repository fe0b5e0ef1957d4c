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
    """overfit-fB is an input only with distill_map.surface neural; overfit-fA too when the smoothness
    acts on the surface-to-surface map (neural_smoothness: surface_map)."""
    p = stage_params(config, "distill_map", wildcards.dataset)
    if p["surface"] != "neural":
        return {}
    base = f"{RES}/{wildcards.dataset}/pairs/{wildcards.src}/{wildcards.tgt}"
    out = {"surface_b": f"{base}/overfit-fB.h5"}
    if p["neural_smoothness"] == "surface_map":
        out["surface_a"] = f"{base}/overfit-fA.h5"
    return out


def surface_args(wildcards, input):
    return " ".join(f"--{key.replace('_', '-')} {input[key]}" for key in ("surface_a", "surface_b") if key in input.keys())


rule distill_map:
    input:
        unpack(neural_surfaces),
        cut_a=PAIR_DIR + "/cut-slim-A.h5",
        cut_b=PAIR_DIR + "/cut-slim-B.h5",
        matches=rules.lift_matches.output.artifact,
    output:
        artifact=PAIR_DIR + "/distill-map.h5",
    params:
        flags=flags("distill_map"),
        code=code("distill-map"),
        script=stage_script("distill-map"),
        surface_args=surface_args,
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


rule refine_map:
    # ZoomOut from our map, checked per direction, then h distilled again from distill-map's weights
    # (nssm/stage_refine.py); in the DAG where refine_map.enabled (the default).
    input:
        unpack(neural_surfaces),
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        cut_a=PAIR_DIR + "/cut-slim-A.h5",
        cut_b=PAIR_DIR + "/cut-slim-B.h5",
        distill=rules.distill_map.output.artifact,
    output:
        artifact=PAIR_DIR + "/refine-map.h5",
    params:
        flags=flags("refine_map"),
        code=code("refine-map"),
        script=stage_script("refine-map"),
        surface_args=lambda wildcards, input: f"--surface-b {input.surface_b}" if "surface_b" in input.keys() else "",
    log:
        LOGS + "/pairs/{src}/{tgt}/refine-map.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/refine-map.tsv"
    threads: threads_of("refine_map")
    resources:
        **resources_of("refine_map"),
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --cut-a {input.cut_a}"
        " --cut-b {input.cut_b} --distill {input.distill} {params.surface_args} --out {output.artifact}"
        " {params.flags} --threads {threads} > {log} 2>&1"
