# The aggregate targets besides `all` (the Snakefile): demo, baselines, bench, matches, layouts, figures,
# maps, intake_all. Their target lists are in common_targets.smk.

DEMO_STEM = f"{RES}/bench/demo"


rule demo:
    # No output files on purpose: it always runs (a few seconds), so every `make demo` ends on the summary
    # and a page of the current results.
    input:
        [p for m in our_methods("toy") for p in pair_outputs("toy", f"evaluate-{m}")],
        dataset_figures("toy"),
    run:
        write_batch_report(f"{DEMO_STEM}.html", f"{DEMO_STEM}.config.yaml", demo_config())
        print_summary(["toy"], f"{DEMO_STEM}.html")


rule baselines:
    input:
        all_baseline_outputs(),


rule bench:
    # One command for a dataset's dev list end to end:  snakemake --cores 2 bench --config run=faust_r
    # (Snakemake skips it when a pair failed; `report` is the target that lists failed pairs with their errors)
    input:
        all_our_outputs(),
        all_baseline_outputs(),
    output:
        table=report(f'{RES}/bench/batch-{config["run"].replace(",", "+")}.md', caption="../report/bench_table.rst",
                     category="Results table"),
    params:
        script=str(REPO / "scripts" / "bench_table.py"),
        sets=[(name, str(_repo_path(config["datasets"][name]["pairs"])), config["datasets"][name]["limit"],
               " ".join(report_methods(name)), config["datasets"][name]["adapter"], str(dataset_root(name)))
              for name in run_datasets(config) if has_ground_truth(name)],  # nothing to score without
    run:
        for name, pairs, limit, methods, adapter_name, root in params.sets:
            shell(
                "{PYTHON} {params.script} --results {RES} --dataset {name} --pairs {pairs} --limit {limit}"
                " --methods {methods} --adapter {adapter_name} --root {root} --out {RES}/bench/{name}.md"
            )
        if params.sets:
            tables = " ".join(f"{RES}/bench/{s[0]}.md" for s in params.sets)
            shell("cat {tables} > {output.table}")
        else:
            Path(output.table).write_text("No dataset of this run has ground truth (adapter files): nothing to "
                                          "score. `snakemake maps` exports their maps.\n")


rule matches:
    input:
        all_pair_outputs("lift-matches"),


rule layouts:
    # cones and both cut+SLIM layouts of every pair (the parameterisation benchmark's input)
    input:
        all_pair_outputs("cut-slim-A"),
        all_pair_outputs("cut-slim-B"),


rule figures:
    input:
        all_pair_figures(),


rule maps:
    # One's own meshes:  snakemake --cores 2 maps --config run=mine  (config.yaml's dataset `mine`)
    input:
        all_export_outputs(),


rule intake_all:
    input:
        all_shape_outputs("intake"),
