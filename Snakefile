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
include: "workflow/rules/common_targets.smk"
include: "workflow/rules/intake.smk"
include: "workflow/rules/views.smk"
include: "workflow/rules/parameterisation.smk"
include: "workflow/rules/maps.smk"
include: "workflow/rules/evaluation.smk"
include: "workflow/rules/export.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/targets.smk"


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


# The batches end on the same summary (a run with nothing to do prints nothing: `python scripts/summary.py`).
onsuccess:
    _targets = set(workflow.dag_settings.targets or ()) or {"all"}
    if workflow.is_main_process and _targets & {"all", "bench", "report", "maps"}:
        print_summary(run_datasets(config), f"{REPORT_STEM}.html" if "report" in _targets else None)
