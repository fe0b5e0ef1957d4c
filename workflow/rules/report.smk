# The batch report: one static HTML page per run, results/bench/<run>.html, beside the exact resolved
# config it was made with (results/bench/<run>.config.yaml). `snakemake --cores 2 --keep-going report`
# computes the run's pairs (ours and the baselines) and writes the page; when some jobs fail, Snakemake
# skips this rule, so the onerror handler below writes the page anyway, with the failed pairs and
# the error of each, read from the logs.

REPORT_STEM = f'{RES}/bench/{config["run"].replace(",", "+")}'


rule report:
    # No output files on purpose: the page is rewritten on every `snakemake report` (a few seconds), so it
    # always shows the current results and config. Declared outputs would go stale: once the page written
    # after a failure exists, Snakemake would not rebuild the failed pairs' missing evaluations for it.
    input:
        all_our_outputs(),
        all_baseline_outputs(),
    run:
        write_batch_report(f"{REPORT_STEM}.html", f"{REPORT_STEM}.config.yaml")


onerror:
    if "report" in set(workflow.dag_settings.targets or ()):
        try:
            write_batch_report(f"{REPORT_STEM}.html", f"{REPORT_STEM}.config.yaml")
            print(f"some jobs failed; {REPORT_STEM}.html lists them with their errors", file=sys.stderr)
        except Exception as exc:  # the run already failed; say why the page is missing, keep the real error
            print(f"the report could not be written after the failure: {exc}", file=sys.stderr)
