"""The stages and methods of the pipeline: the one table that the rules, the layouts, the report and
the evaluation read.

A stage has two names: its id (``cut-slim``: script ``stages/cut-slim.py``, artifacts ``cut-slim*.h5``,
logs) and its module name (``cut_slim``: module ``nssm.stages.cut_slim``, Snakemake rule, config
section and resources key). It writes the artifacts named in ``artifacts`` (overfit writes
``overfit-fA`` and ``overfit-fB``); the figures and the export write no artifact.

This module imports nothing of the stages: every stage's code fingerprint would otherwise include
every other stage (nssm.provenance).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Stage:
    id: str
    module: str
    scope: str  # "shape" (cached per shape, shared by pairs) or "pair"
    artifacts: tuple[str, ...]
    baseline: bool = False


STAGES = (
    Stage("intake", "intake", "shape", ("intake",)),
    Stage("render-views", "render_views", "shape", ("render-views",)),
    Stage("vit-features", "vit_features", "shape", ("vit-features",)),
    Stage("align", "align", "pair", ("align",)),
    Stage("lift-matches", "lift_matches", "pair", ("lift-matches",)),
    Stage("cone-selection", "cone_selection", "pair", ("cone-selection",)),
    Stage("cut-slim", "cut_slim", "pair", ("cut-slim",)),
    Stage("overfit", "overfit", "pair", ("overfit-fA", "overfit-fB")),
    Stage("distill-map", "distill_map", "pair", ("distill-map",)),
    Stage("refine-map", "refine_map", "pair", ("refine-map",)),
    Stage("evaluate", "evaluate", "pair", ("evaluate",)),
    Stage("baseline-zoomout", "baseline_zoomout", "pair", ("baseline-zoomout",), baseline=True),
    Stage("baseline-icp", "baseline_icp", "pair", ("baseline-icp",), baseline=True),
    Stage("baseline-bim", "baseline_bim", "pair", ("baseline-bim",), baseline=True),
    Stage("pair-figures", "pair_figures", "pair", ()),
    Stage("export-map", "export_map", "pair", ()),
)

STAGE_BY_ID = {s.id: s for s in STAGES}
# artifact stage name (as in nssm_stage and the layouts) -> the stage that writes it
ARTIFACT_OWNER = {name: s for s in STAGES for name in s.artifacts}
# every artifact kind, pipeline order first, then the baselines (the order of docs/artifacts.md)
ARTIFACT_STAGES = tuple(name for s in STAGES if not s.baseline for name in s.artifacts)
BASELINE_STAGES = tuple(name for s in STAGES if s.baseline for name in s.artifacts)

# Benchmark file stems (Snakemake's per-job TSVs, one per artifact) of the stages a map is made of.
SHAPE_STEPS = ("intake", "render-views", "vit-features")
PAIR_STEPS = ("align", "lift-matches", "cone-selection", "cut-slim-A", "cut-slim-B", "distill-map")
# Pair steps only in some configurations (neural surfaces, refinement): counted where they ran.
OPTIONAL_PAIR_STEPS = ("overfit-fA", "overfit-fB", "refine-map")


@dataclass(frozen=True)
class Method:
    """A map the DAG computes and evaluates. ``map_stage`` wrote its dense maps to ``map_file`` in the pair
    folder; ``chain`` are the pair artifacts its evaluation needs, ``shape_steps`` the shape artifacts,
    ``seconds`` the pair steps whose seconds make its map (the shape stages are shared between pairs)."""

    name: str
    map_stage: str
    map_file: str
    ours: bool
    chain: tuple[str, ...]
    shape_steps: tuple[str, ...] = SHAPE_STEPS
    seconds: tuple[str, ...] = ()
    # a vertex map A -> B and B -> A stored in map_file under these fields, instead of its dense maps
    vertex_fields: tuple[str, str] | None = None


_OUR_CHAIN = ("align", "lift-matches", "cone-selection", "cut-slim-A", "cut-slim-B", "overfit-fA", "overfit-fB",
              "distill-map")

# nssm is our final map: refine-map's where refine_map.enabled (the default), else distill-map's
# (method_source); nssm_distill is distill-map's map before the refinement and nssm_zoomout refine-map's
# guided ZoomOut vertex map, which the final map is distilled from (both only where refine-map runs).
# nssm_zoomout is neither seamless nor bijective: a vertex-to-vertex map, for users who want accuracy alone.
METHODS = (
    Method("nssm", "refine-map", "refine-map.h5", True, _OUR_CHAIN + ("refine-map",),
           seconds=PAIR_STEPS + ("refine-map",)),
    Method("nssm_distill", "distill-map", "distill-map.h5", True, _OUR_CHAIN, seconds=PAIR_STEPS),
    Method("nssm_zoomout", "refine-map", "refine-map.h5", True, _OUR_CHAIN + ("refine-map",),
           seconds=PAIR_STEPS + ("refine-map",), vertex_fields=("zoomout_vertex_ab", "zoomout_vertex_ba")),
    # zoomout: pyFM's README quick start; zoomout_unit: the same at unit areas (the stronger of the two depends on
    # the dataset); zoomout_paper: as the NSSM paper ran it
    Method("zoomout", "baseline-zoomout", "baseline-zoomout.h5", False, ("baseline-zoomout",), ("intake",),
           ("baseline-zoomout",)),
    Method("zoomout_unit", "baseline-zoomout", "baseline-zoomout_unit.h5", False, ("baseline-zoomout_unit",),
           ("intake",), ("baseline-zoomout_unit",)),
    Method("zoomout_paper", "baseline-zoomout", "baseline-zoomout_paper.h5", False, ("baseline-zoomout_paper",),
           ("intake",), ("baseline-zoomout_paper",)),
    Method("icp", "baseline-icp", "baseline-icp.h5", False, ("align", "baseline-icp"), seconds=("baseline-icp",)),
    Method("bim", "baseline-bim", "baseline-bim.h5", False, ("baseline-bim",), ("intake",), ("baseline-bim",)),
)
METHOD_BY_NAME = {m.name: m for m in METHODS}


def refine_enabled(config: dict, dataset: str) -> bool:
    """refine_map.enabled for a dataset (its overrides win); true when a config predates the stage."""
    section = dict(config.get("refine_map", {}))
    section.update(config["datasets"][dataset].get("overrides", {}).get("refine_map", {}))
    return bool(section.get("enabled", True))


def our_methods(refined: bool) -> list[str]:
    """Our evaluated methods: the final map, and the map before refinement where refine-map runs."""
    return [m.name for m in METHODS if m.ours and (refined or m.name == "nssm")]


def method_source(name: str, refined: bool) -> Method:
    """The method whose map ``name`` is: nssm is distill-map's map where refine-map does not run."""
    if name == "nssm" and not refined:
        return METHOD_BY_NAME["nssm_distill"]
    return METHOD_BY_NAME[name]
