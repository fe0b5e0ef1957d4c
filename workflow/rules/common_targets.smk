# Python helpers, continued (common.smk split by topic): the methods each dataset computes, the target
# lists of the aggregate rules, the batch page and the console summary. Functions only, no rules.

import subprocess


# Which methods a dataset computes (nssm.catalog).


def refine_enabled(dataset):
    return catalog.refine_enabled(config, dataset)


def map_source(dataset, method):
    """(stage that wrote the method's dense maps, its file name in the pair folder)."""
    m = catalog.method_source(method, refine_enabled(dataset))
    return m.map_stage, m.map_file


def our_methods(dataset):
    return catalog.our_methods(refine_enabled(dataset))


def dataset_methods(dataset):
    """Our methods and the configured baselines the DAG computes for this dataset (bim only where it is stored)."""
    return our_methods(dataset) + dataset_baselines(config["datasets"][dataset]["adapter"], config["baselines"])


def report_methods(dataset):
    """dataset_methods plus the baselines shown from stored results only (SHREC'07's BIM errors)."""
    entry = config["datasets"][dataset]
    return dataset_methods(dataset) + stored_result_baselines(entry["adapter"], config["baselines"])


def has_ground_truth(dataset):
    """Whether the dataset's adapter has ground truth (so its pairs get evaluate and baseline jobs)."""
    return adapter(config["datasets"][dataset]["adapter"]).has_ground_truth


# The target lists of `all`, `baselines`, `maps`, `figures` and `demo`.


def all_our_outputs():
    """Our evaluate artifacts (final map, and the map before refinement where refine-map runs); none for a
    dataset without ground truth (adapter files: `all` exports its maps instead, workflow/rules/export.smk)."""
    return [path for name in run_datasets(config)
            if has_ground_truth(name)
            for method in our_methods(name)
            for path in pair_outputs(name, f"evaluate-{method}")]


def all_baseline_outputs():
    """The baselines' evaluate artifacts of every pair of the datasets named by `run` (none for a dataset
    without ground truth: adapter files)."""
    return [
        path
        for name in run_datasets(config)
        if has_ground_truth(name)
        for method in dataset_baselines(config["datasets"][name]["adapter"], config["baselines"])
        for path in pair_outputs(name, f"evaluate-{method}")
    ]


def dataset_exports(dataset):
    """The exported map files of every pair of ``dataset``."""
    return [path for src, tgt in MANIFEST[dataset][0]
            for path in expand(rules.export_map.output, dataset=dataset, src=src, tgt=tgt)]


def all_export_outputs():
    """The exported maps of every pair of the datasets named by `run` (the `maps` target)."""
    return [path for name in run_datasets(config) for path in dataset_exports(name)]


def unevaluated_export_outputs():
    """The exported maps of the datasets of `run` that have no ground truth (what `all` gives them)."""
    return [path for name in run_datasets(config) if not has_ground_truth(name) for path in dataset_exports(name)]


def all_pair_figures():
    """Every figure file of every pair of the datasets named by `run` (the `figures` target)."""
    return [
        path
        for name in run_datasets(config)
        for src, tgt in MANIFEST[name][0]
        for path in expand(rules.pair_figures.output, dataset=name, src=src, tgt=tgt)
    ]


def dataset_figures(dataset):
    """The figure files of every pair of ``dataset``."""
    return [path for src, tgt in MANIFEST[dataset][0]
            for path in expand(rules.pair_figures.output, dataset=dataset, src=src, tgt=tgt)]


# The batch page and the console summary.

REPORT_SCRIPT = REPO / "scripts" / "report_html.py"


def write_batch_report(html_path, config_path, cfg=None):
    """The page of the datasets ``cfg`` (default: the run's config) names, beside that config."""
    import yaml

    Path(config_path).parent.mkdir(parents=True, exist_ok=True)
    Path(config_path).write_text(yaml.safe_dump(dict(config if cfg is None else cfg), sort_keys=False))
    subprocess.run(
        [PYTHON, str(REPORT_SCRIPT), "--results", RES, "--config", str(config_path), "--out", str(html_path)],
        check=True,
    )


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
