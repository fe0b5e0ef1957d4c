# Per-shape renders and features (computed once per shape for a whole batch; alignment only
# shifts view indices on the shared yaw grid), then the per-pair alignment and fuzzy matches.


rule render_views:
    input:
        intake=f"{SHAPE_DIR}/intake.h5",
    output:
        artifact=f"{SHAPE_DIR}/render-views.h5",
    params:
        **stage("render-views"),
    log:
        f"{LOGS}/shapes/{{shape}}/render-views.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/shapes/{{shape}}/render-views.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("render_views")
    resources:
        **resources_of("render_views"),
    shell:
        stage_shell(
            "--intake {input.intake}"
        )


rule vit_features:
    input:
        views=f"{SHAPE_DIR}/render-views.h5",
        intake=f"{SHAPE_DIR}/intake.h5",
    output:
        artifact=f"{SHAPE_DIR}/vit-features.h5",
    params:
        **stage("vit-features"),
    log:
        f"{LOGS}/shapes/{{shape}}/vit-features.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/shapes/{{shape}}/vit-features.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("vit_features")
    resources:
        **resources_of("vit_features"),
    shell:
        stage_shell(
            "--views {input.views} --intake {input.intake}"
        )


rule align:
    input:
        features_a=shape_file("vit-features", "src"),
        features_b=shape_file("vit-features", "tgt"),
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
    output:
        artifact=f"{PAIR_DIR}/align.h5",
    params:
        **stage("align"),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/align.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/align.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("align")
    resources:
        **resources_of("align"),
    shell:
        stage_shell(
            "--features-a {input.features_a} --features-b {input.features_b} --intake-a {input.intake_a} "
            "--intake-b {input.intake_b}"
        )


rule lift_matches:
    input:
        views_a=shape_file("render-views", "src"),
        views_b=shape_file("render-views", "tgt"),
        features_a=shape_file("vit-features", "src"),
        features_b=shape_file("vit-features", "tgt"),
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        align=rules.align.output.artifact,
    output:
        artifact=f"{PAIR_DIR}/lift-matches.h5",
    params:
        saliency=lambda wildcards: stage_params(config, "vit_features", wildcards.dataset)["saliency_threshold"],
        **stage("lift-matches"),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/lift-matches.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/lift-matches.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("lift_matches")
    resources:
        **resources_of("lift_matches"),
    shell:
        stage_shell(
            "--views-a {input.views_a} --views-b {input.views_b} --features-a {input.features_a} "
            "--features-b {input.features_b} --intake-a {input.intake_a} --intake-b {input.intake_b} "
            "--align {input.align} --saliency-threshold {params.saliency}"
        )
