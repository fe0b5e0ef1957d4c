# Cones from the fuzzy matches, then the cut and seamless SLIM parameterisation of each side.


rule cone_selection:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        matches=rules.lift_matches.output.artifact,
    output:
        artifact=PAIR_DIR + "/cone-selection.h5",
    params:
        **stage("cone-selection"),
    log:
        LOGS + "/pairs/{src}/{tgt}/cone-selection.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/cone-selection.tsv"
    threads: threads_of("cone_selection")
    resources:
        **resources_of("cone_selection"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --matches {input.matches}"
        )


def cut_guide_inputs(wildcards):
    """B's cut follows the images of A's under the fuzzy matches (cut_slim.guide_b: matches): side B then
    reads A's intake and the matches too."""
    if wildcards.side != "B" or stage_params(config, "cut_slim", wildcards.dataset)["guide_b"] != "matches":
        return {}
    matches = rules.lift_matches.output.artifact.format(dataset=wildcards.dataset, src=wildcards.src, tgt=wildcards.tgt)
    return {"intake_a": shape_file("intake", "src")(wildcards), "matches": matches}


def cut_guide_args(wildcards, input):
    return " ".join(f"--{key.replace('_', '-')} {input[key]}" for key in ("intake_a", "matches") if key in input.keys())


rule cut_slim:
    input:
        unpack(cut_guide_inputs),
        intake=side_shape_file("intake"),
        cones=rules.cone_selection.output.artifact,
    output:
        artifact=PAIR_DIR + "/cut-slim-{side}.h5",
    params:
        **stage("cut-slim"),
        guide_args=cut_guide_args,
    log:
        LOGS + "/pairs/{src}/{tgt}/cut-slim-{side}.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/cut-slim-{side}.tsv"
    threads: threads_of("cut_slim")
    resources:
        **resources_of("cut_slim"),
    shell:
        stage_shell(
            "--intake {input.intake} --cones {input.cones} --side {wildcards.side} {params.guide_args}"
        )
