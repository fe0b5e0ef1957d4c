# nssm: semantic surface maps between genus-zero meshes, as a stage-cached Snakemake DAG.
# Rules live in workflow/rules/, one file per phase; every stage is a script in stages/.
# Targets: all (ours and the baselines on the pairs of the datasets named by `run`), demo (the
# bundled toy pair), bench (all, then the results table), baselines (only the baselines' evaluations),
# matches (fuzzy matches only), intake_all.

configfile: "config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/intake.smk"
include: "workflow/rules/views.smk"
include: "workflow/rules/parameterisation.smk"
include: "workflow/rules/maps.smk"
include: "workflow/rules/evaluation.smk"
include: "workflow/rules/figures.smk"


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


rule bench:
    # One command for a dataset's dev list end to end:  snakemake --cores 2 bench --config run=faust_r
    # (--keep-going lets the table list failed pairs with their errors)
    input:
        all_pair_outputs("evaluate-nssm"),
        [all_pair_outputs(f"evaluate-{method}") for method in config["baselines"]],
    output:
        table=RES + "/bench/batch-" + config["run"].replace(",", "+") + ".md",
    params:
        script=str(REPO / "scripts" / "bench_table.py"),
        methods=" ".join(["nssm"] + list(config["baselines"])),
        sets=[(name, str(_repo_path(config["datasets"][name]["pairs"])), config["datasets"][name]["limit"])
              for name in run_datasets(config)],
    run:
        for name, pairs, limit in params.sets:
            shell(
                "{PYTHON} {params.script} --results {RES} --dataset {name} --pairs {pairs} --limit {limit}"
                " --methods {params.methods} --out {RES}/bench/{name}.md"
            )
        shell("cat " + " ".join(f"{RES}/bench/{name}.md" for name, _, _ in params.sets) + " > {output.table}")


rule matches:
    input:
        all_pair_outputs("lift-matches"),


rule figures:
    input:
        all_pair_figures(),


rule intake_all:
    input:
        all_shape_outputs("intake"),
