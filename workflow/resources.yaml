# Threads, memory (mem_mb, MB) and wall time (runtime, minutes) per rule: the one place the
# workflow's resource requests are defined (read by threads_of / resources_of in
# workflow/rules/common.smk). Memory and time come from measured peaks: scripts/resources_table.py
# --suggest (1.5x the peak RSS rounded up to 256 MB, at least 512; 3x the slowest job, at least
# 5 min); the measurements and this table side by side are in docs/resources.md. Threads are what
# the stage can use (torch in distill-map and overfit, onnxruntime in vit-features' dinov2 backend).
# A rule without an entry gets `default`. Memory and time are multiplied by the attempt (retries).
# Override: the config's `resources` section (also per dataset), or a profile's set-threads /
# set-resources (see workflow/profiles/slurm/config.yaml).
default: {threads: 1, mem_mb: 2048, runtime: 30}
intake: {threads: 1, mem_mb: 512, runtime: 5}
render_views: {threads: 1, mem_mb: 768, runtime: 5}
vit_features: {threads: 2, mem_mb: 768, runtime: 5}
align: {threads: 1, mem_mb: 512, runtime: 5}
lift_matches: {threads: 1, mem_mb: 768, runtime: 5}
cone_selection: {threads: 1, mem_mb: 512, runtime: 5}
cut_slim: {threads: 1, mem_mb: 512, runtime: 5}
# overfit, either side (defaults: 500 iterations, 16..64 feature grid): 484 MB peak RSS, 91-114 s per side on
# 2 loaded cores (bench/bench_surface.py, FAUST tr_reg_002 -> tr_reg_007); same rule as above.
overfit: {threads: 1, mem_mb: 768, runtime: 6}
distill_map: {threads: 1, mem_mb: 768, runtime: 31}
refine_map: {threads: 1, mem_mb: 1024, runtime: 20}
baseline_zoomout: {threads: 1, mem_mb: 512, runtime: 5}
baseline_icp: {threads: 1, mem_mb: 512, runtime: 5}
baseline_bim: {threads: 1, mem_mb: 512, runtime: 5}
evaluate: {threads: 1, mem_mb: 512, runtime: 7}
pair_figures: {threads: 1, mem_mb: 512, runtime: 5}
export_map: {threads: 1, mem_mb: 512, runtime: 5}
