# Export: every pair's final map (map_source(dataset, "nssm"): refine-map's, or distill-map's with
# refine_map.enabled false) in the input files' own numbering, as files a user opens without nssm
# (nssm/maps/export.py): results/<dataset>/pairs/<src>/<tgt>/export/. The `maps` target builds them for the
# pairs of `run`; `all` also builds them for the datasets without ground truth (adapter files), which
# have no evaluations.

EXPORT_DIR = f"{PAIR_DIR}/export"


rule export_map:
    input:
        intake_a=shape_file("intake", "src"),
        intake_b=shape_file("intake", "tgt"),
        map=final_map,
        mesh_a=pair_mesh("src"),
        mesh_b=pair_mesh("tgt"),
    output:
        txt_ab=f"{EXPORT_DIR}/map_A_to_B.txt",
        txt_ba=f"{EXPORT_DIR}/map_B_to_A.txt",
        vts_ab=f"{EXPORT_DIR}/map_A_to_B.vts",
        vts_ba=f"{EXPORT_DIR}/map_B_to_A.vts",
        npz=f"{EXPORT_DIR}/map.npz",
        readme=f"{EXPORT_DIR}/README.txt",
    params:
        **stage("export-map"),
        map_stage=lambda wildcards: map_source(wildcards.dataset, "nssm")[0],
        mesh_a=lambda wildcards: pair_mesh_path(wildcards, "src"),
        mesh_b=lambda wildcards: pair_mesh_path(wildcards, "tgt"),
        out_dir=lambda wildcards, output: str(Path(output.npz).parent),
    log:
        f"{LOGS}/pairs/{{src}}/{{tgt}}/export-map.log",
    benchmark:
        f"{RES}/{{dataset}}/benchmarks/pairs/{{src}}/{{tgt}}/export-map.tsv"
    conda:
        CONDA_ENV
    threads: threads_of("export_map")
    resources:
        **resources_of("export_map"),
    shell:
        stage_shell(
            "--intake-a {input.intake_a} --intake-b {input.intake_b} --map {input.map} "
            "--map-stage {params.map_stage} --mesh-a {params.mesh_a} --mesh-b {params.mesh_b} "
            "--out-dir {params.out_dir}",
            out=None
        )

