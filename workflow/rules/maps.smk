# Neural surfaces of both sides, then the distilled seamless map.


rule overfit:
    # one rule for both sides: overfit-fA.h5 (f_A) and overfit-fB.h5 (f_B)
    input:
        cut=rules.cut_slim.output.artifact,
    output:
        artifact=PAIR_DIR + "/overfit-f{side}.h5",
    params:
        **stage("overfit"),
    log:
        LOGS + "/pairs/{src}/{tgt}/overfit-f{side}.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/overfit-f{side}.tsv"
    threads: threads_of("overfit")
    resources:
        **resources_of("overfit"),
    shell:
        stage_shell(
            "--cut {input.cut} --side {wildcards.side}"
        )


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
        cut_a=for_side(rules.cut_slim.output.artifact, "A"),
        cut_b=for_side(rules.cut_slim.output.artifact, "B"),
        matches=rules.lift_matches.output.artifact,
    output:
        artifact=PAIR_DIR + "/distill-map.h5",
    params:
        **stage("distill-map"),
        surface_args=surface_args,
    log:
        LOGS + "/pairs/{src}/{tgt}/distill-map.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/distill-map.tsv"
    threads: threads_of("distill_map")
    resources:
        **resources_of("distill_map"),
    shell:
        stage_shell(
            "--cut-a {input.cut_a} --cut-b {input.cut_b} --matches {input.matches} {params.surface_args}"
        )


rule refine_map:
    # ZoomOut from our map, checked per direction, then h distilled again from distill-map's weights
    # (nssm/stages/refine_map.py); in the DAG where refine_map.enabled (the default).
    input:
        unpack(neural_surfaces),
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        cut_a=for_side(rules.cut_slim.output.artifact, "A"),
        cut_b=for_side(rules.cut_slim.output.artifact, "B"),
        distill=rules.distill_map.output.artifact,
    output:
        artifact=PAIR_DIR + "/refine-map.h5",
    params:
        **stage("refine-map"),
        surface_args=lambda wildcards, input: f"--surface-b {input.surface_b}" if "surface_b" in input.keys() else "",
    log:
        LOGS + "/pairs/{src}/{tgt}/refine-map.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/refine-map.tsv"
    threads: threads_of("refine_map")
    resources:
        **resources_of("refine_map"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --cut-a {input.cut_a} "
            "--cut-b {input.cut_b} --distill {input.distill} {params.surface_args}"
        )
