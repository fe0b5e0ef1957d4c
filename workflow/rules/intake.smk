rule intake:
    input:
        unpack(orientation_reference),  # up_axis match: the shape this one is turned to stand like
        mesh=get_mesh,
    output:
        artifact=f"{SHAPE_DIR}/intake.h5",
    params:
        mesh=mesh_path,
        mesh_sha256=mesh_checksum,  # a changed file or root reruns intake, whatever its mtime
        reference_args=orientation_reference_args,
        **stage("intake"),
    log:
        f"{LOGS}/shapes/{{shape}}/intake.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/shapes/{{shape}}/intake.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("intake")
    resources:
        **resources_of("intake"),
    shell:
        stage_shell(
            "--mesh {params.mesh} {params.reference_args}"
        )
