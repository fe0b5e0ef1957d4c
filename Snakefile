# nssm: semantic surface maps between genus-zero meshes, as a stage-cached Snakemake DAG.
# Rules live in workflow/rules/, one file per phase; every stage is a script in stages/.
# Targets: all (ours and the baselines on the pairs of the datasets named by `run`), demo (the
# bundled toy pair: ours, its figures, a static page results/bench/demo.html and a console summary),
# bench (all, then the results table), baselines (only the baselines' evaluations), matches (fuzzy
# matches only), layouts (cones and cut+SLIM layouts only), intake_all, report (all, then one static
# HTML page per run: results/bench/<run>.html), maps (every pair's final map exported in the input
# files' own numbering: results/<dataset>/pairs/<src>/<tgt>/export/; `all` builds them too for the
# datasets without ground truth, adapter files: one's own meshes).

configfile: "config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/intake.smk"
include: "workflow/rules/views.smk"
include: "workflow/rules/parameterisation.smk"
include: "workflow/rules/maps.smk"
include: "workflow/rules/evaluation.smk"
include: "workflow/rules/export.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/report.smk"


# Python `run:` rules that only collect tables: on a cluster they run in the main process, not as jobs.
localrules:
    bench,
    report,
    demo,


rule all:
    input:
        all_our_outputs(),
        all_baseline_outputs(),
        unevaluated_export_outputs(),
    default_target: True


DEMO_STEM = RES + "/bench/demo"


def dataset_figures(dataset):
    """The figure files of every pair of ``dataset``."""
    return [path for src, tgt in MANIFEST[dataset][0]
            for path in expand(rules.pair_figures.output, dataset=dataset, src=src, tgt=tgt)]


def print_summary(datasets, report=None):
    """The console summary: per pair and method (every evaluate-*.h5 present) Acc / Bij / Inv, the map,
    the figures and the report page. ``datasets``: names."""
    from nssm.report.summary import summary_text

    print(summary_text(RES, {name: MANIFEST[name][0] for name in datasets}, report), end="", flush=True)


def demo_config():
    """The config the demo page is made with: the toy dataset, and only the baselines evaluated on it
    (the demo computes ours; baselines appear once `snakemake baselines` has run them)."""
    cfg = dict(config)
    cfg["run"] = "toy"
    pairs = MANIFEST["toy"][0]
    cfg["baselines"] = [m for m in config["baselines"]
                        if all(Path(f"{RES}/toy/pairs/{src}/{tgt}/evaluate-{m}.h5").exists() for src, tgt in pairs)]
    return cfg


rule demo:
    # No output files on purpose: it always runs (a few seconds), so every `make demo` ends on the summary
    # and a page of the current results.
    input:
        [p for m in our_methods("toy") for p in pair_outputs("toy", f"evaluate-{m}")],
        dataset_figures("toy"),
    run:
        write_batch_report(DEMO_STEM + ".html", DEMO_STEM + ".config.yaml", demo_config())
        print_summary(["toy"], DEMO_STEM + ".html")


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
        table=RES + "/bench/batch-" + config["run"].replace(",", "+") + ".md",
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
            shell("cat " + " ".join(f"{RES}/bench/{s[0]}.md" for s in params.sets) + " > {output.table}")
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


# The batches end on the same summary (a run with nothing to do prints nothing: `python scripts/summary.py`).
onsuccess:
    _targets = set(workflow.dag_settings.targets or ()) or {"all"}
    if workflow.is_main_process and _targets & {"all", "bench", "report", "maps"}:
        print_summary(run_datasets(config), REPORT_STEM + ".html" if "report" in _targets else None)
