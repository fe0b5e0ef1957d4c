# Cones from the fuzzy matches, then the cut and seamless SLIM parameterisation of each side.


rule cone_selection:
    input:
        unpack(cone_landmark_inputs),
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        matches=rules.lift_matches.output.artifact,
    output:
        artifact=f"{PAIR_DIR}/cone-selection.h5",
    params:
        **stage("cone-selection"),
        landmark_args=features_args,
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/cone-selection.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/cone-selection.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("cone_selection")
    resources:
        **resources_of("cone_selection"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --matches {input.matches} {params.landmark_args}"
        )


rule cut_slim:
    input:
        unpack(cut_guide_inputs),
        intake=side_shape_file("intake"),
        cones=rules.cone_selection.output.artifact,
    output:
        artifact=f"{PAIR_DIR}/cut-slim-{{side}}.h5",
    params:
        **stage("cut-slim"),
        guide_args=cut_guide_args,
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/cut-slim-{{side}}.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/cut-slim-{{side}}.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("cut_slim")
    resources:
        **resources_of("cut_slim"),
    shell:
        stage_shell(
            "--intake {input.intake} --cones {input.cones} --side {wildcards.side} {params.guide_args}"
        )
