# nssm: semantic surface maps between genus-zero meshes, as a stage-cached Snakemake DAG.
# Rules live in workflow/rules/, one file per phase; every stage is a script in stages/.
# Targets: all (ours and the baselines on the pairs of the datasets named by `run`), demo (the
# bundled toy pair), baselines (only the baselines' evaluations), matches (fuzzy matches only), intake_all.

configfile: "config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/intake.smk"
include: "workflow/rules/views.smk"
include: "workflow/rules/parameterisation.smk"
include: "workflow/rules/maps.smk"
include: "workflow/rules/evaluation.smk"


rule all:
    input:
        all_pair_outputs("evaluate-nssm"),
        [all_pair_outputs(f"evaluate-{method}") for method in config["baselines"]],
    default_target: True


rule demo:
    input:
        pair_outputs("toy", "evaluate-nssm"),


rule baselines:
    input:
        [all_pair_outputs(f"evaluate-{method}") for method in config["baselines"]],


rule matches:
    input:
        all_pair_outputs("lift-matches"),


rule intake_all:
    input:
        all_shape_outputs("intake"),
