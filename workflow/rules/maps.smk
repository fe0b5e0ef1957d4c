# Neural surfaces of both sides, then the distilled seamless map.


rule overfit:
    # one rule for both sides: overfit-fA.h5 (f_A) and overfit-fB.h5 (f_B)
    input:
        cut=rules.cut_slim.output.artifact,
    output:
        artifact=f"{PAIR_DIR}/overfit-f{{side}}.h5",
    params:
        **stage("overfit"),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/overfit-f{{side}}.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/overfit-f{{side}}.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("overfit")
    resources:
        **resources_of("overfit"),
    shell:
        stage_shell(
            "--cut {input.cut} --side {wildcards.side}"
        )


rule distill_map:
    input:
        unpack(neural_surfaces),
        cut_a=for_side(rules.cut_slim.output.artifact, "A"),
        cut_b=for_side(rules.cut_slim.output.artifact, "B"),
        matches=rules.lift_matches.output.artifact,
    output:
        artifact=f"{PAIR_DIR}/distill-map.h5",
    params:
        **stage("distill-map"),
        surface_args=surface_args,
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/distill-map.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/distill-map.tsv"
    conda:
        CONDA_ENV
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
        unpack(refine_optional_inputs),
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        cut_a=for_side(rules.cut_slim.output.artifact, "A"),
        cut_b=for_side(rules.cut_slim.output.artifact, "B"),
        distill=rules.distill_map.output.artifact,
        matches=rules.lift_matches.output.artifact,
    output:
        artifact=f"{PAIR_DIR}/refine-map.h5",
    params:
        **stage("refine-map"),
        landmark_args=features_args,
        surface_args=lambda wildcards, input: f"--surface-b {input.surface_b}" if "surface_b" in input.keys() else "",
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/refine-map.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/refine-map.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("refine_map")
    resources:
        **resources_of("refine_map"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --cut-a {input.cut_a} "
            "--cut-b {input.cut_b} --distill {input.distill} --matches {input.matches} {params.landmark_args} "
            "{params.surface_args}"
        )
