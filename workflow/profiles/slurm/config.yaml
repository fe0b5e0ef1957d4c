# Run the workflow on a SLURM cluster: every job becomes one sbatch submission.
#
#   .venv/bin/python -m snakemake --profile workflow/profiles/slurm bench --config run=faust_r
#
# Needs snakemake-executor-plugin-slurm (pinned in envs/requirements.txt, installed by make setup)
# and a shared filesystem for the repository and results/. Each job asks for its rule's threads
# (--cpus-per-task), mem_mb (--mem) and runtime (-t, minutes) from workflow/resources.yaml (measured;
# docs/resources.md); memory and time double on the retry below. Stages pass the rule's threads on to
# torch / onnxruntime / BLAS / libigl (--threads).
#
# Retries are for failures a retry can fix: a job killed for memory or time, a lost node, a crash.
# A stage that refused its input (exit 2: "error: stage X failed: ..." in its log, e.g. a genus-3 or
# missing mesh) or is not implemented (exit 3) is not resubmitted; Snakemake prints "not retrying
# <rule> (<wildcards>): a retry cannot fix this failure (<the stage's line>)". Snakemake has no
# per-exit-code retry; the workflow reads the stage's log instead (nssm/retry.py, installed in
# workflow/rules/common.smk). Stale temporaries of killed stages (.X.h5.tmp-PID, X.checkpoint.tmpPID)
# are removed when the workflow starts.
#
# Logs: each stage's own log stays in results/<dataset>/logs/...; SLURM's log of a job is
# .snakemake/slurm_logs/rule_<rule>/<wildcards>/<slurm job id>.log (kept for failed jobs, deleted
# for successful ones unless --slurm-keep-successful-logs); Snakemake's log is .snakemake/log/.
# Resume after a failure or a lost login session: run the same command again. Finished artifacts
# are kept; jobs that were running are redone (rerun-incomplete), and distill-map resumes from its
# checkpoint; truncated artifacts are moved aside and recomputed (workflow/rules/common.smk).

executor: slurm
jobs: 100                 # jobs queued or running at once
keep-going: true          # a failed pair does not stop the others; the report lists it with its error
rerun-incomplete: true
retries: 1                # resubmit a failed job once, with 2x memory and wall time (resources_of),
                          # unless its stage refused its input or is not implemented (see above)
latency-wait: 60          # seconds to wait for outputs to appear on a shared filesystem
printshellcmds: true

# One SLURM job per shape (intake, render-views, vit-features) and one per pair (its stages from align
# on, evaluate and figures included) instead of one per stage: every SLURM job starts Snakemake again in
# its allocation (15-20 s) and waits for the executor's status poll, which cost more than most stages
# themselves. A group job asks for what its widest layer needs (parallel jobs add up, sequential ones take
# the max) and for the sum of its layers' runtimes. The shape jobs stay shared by every pair that needs them.
groups:
  intake: shape
  render_views: shape
  vit_features: shape
  align: pair
  lift_matches: pair
  cone_selection: pair
  cut_slim: pair
  overfit: pair
  distill_map: pair
  refine_map: pair
  baseline_zoomout: pair
  baseline_icp: pair
  baseline_bim: pair
  evaluate: pair
  pair_figures: pair
  export_map: pair

# Site settings: uncomment what your cluster needs (or pass --slurm-... flags).
# default-resources:
#   slurm_partition: cpu
#   slurm_account: my_group
# slurm-no-account: true          # clusters without accounts
# slurm-status-command: squeue    # clusters without slurmdbd (then keep MinJobAge large)

# Per-rule overrides, e.g. for larger meshes than FAUST's (these win over workflow/resources.yaml
# and the config's `resources`; no doubling on retry):
# set-threads:
#   distill_map: 4
# set-resources:
#   distill_map:
#     mem_mb: 4000
#     runtime: 120
