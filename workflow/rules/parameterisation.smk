# Cones from the fuzzy matches, then the cut and seamless SLIM parameterisation of each side.


rule cone_selection:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        matches=rules.lift_matches.output.artifact,
    output:
        artifact=PAIR_DIR + "/cone-selection.h5",
    params:
        flags=flags("cone_selection"),
        code=code("cone-selection"),
        script=stage_script("cone-selection"),
    log:
        LOGS + "/pairs/{src}/{tgt}/cone-selection.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/cone-selection.tsv"
    threads: threads_of("cone_selection")
    resources:
        **resources_of("cone_selection"),
    shell:
        "{PYTHON} {params.script} --intake-a {input.intake_a} --intake-b {input.intake_b} --matches {input.matches}"
        " --out {output.artifact} {params.flags} --threads {threads} > {log} 2>&1"


rule cut_slim:
    input:
        intake=side_shape_file("intake"),
        cones=rules.cone_selection.output.artifact,
    output:
        artifact=PAIR_DIR + "/cut-slim-{side}.h5",
    params:
        flags=flags("cut_slim"),
        code=code("cut-slim"),
        script=stage_script("cut-slim"),
    log:
        LOGS + "/pairs/{src}/{tgt}/cut-slim-{side}.log",
    benchmark:
        RES + "/{dataset}/benchmarks/pairs/{src}/{tgt}/cut-slim-{side}.tsv"
    threads: threads_of("cut_slim")
    resources:
        **resources_of("cut_slim"),
    shell:
        "{PYTHON} {params.script} --intake {input.intake} --cones {input.cones} --side {wildcards.side}"
        " --out {output.artifact} {params.flags} --threads {threads} > {log} 2>&1"
