"""baseline-zoomout (per pair): the ZoomOut baseline (pyFM), A -> B and B -> A, as dense maps that
the evaluate stage scores exactly like ours. ``--preset readme`` (method zoomout): pyFM's README quick
start, 30x30 with the orientation term, ZoomOut to 100; ``--preset readme_unit`` (method zoomout_unit): the
same on both shapes scaled to unit area; ``--preset paper`` (method zoomout_paper): the NSSM paper's
setting, a WKS-fitted 4x4 map refined to 50x50 (nssm/baselines/zoomout.py has all three).
"""

from __future__ import annotations

import logging
from pathlib import Path


from nssm.layout import DENSE_MAP_FIELDS, Layout
from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="baseline-zoomout", section=None, inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B"}, outputs={"out": "baseline-zoomout artifact (.h5)"},
    options=(Option("--preset", choices=["readme", "readme_unit", "paper"], default="readme",
                    help="readme: pyFM's quick start (method zoomout); readme_unit: the same at unit areas "
                         "(zoomout_unit); paper: the NSSM paper's setting (zoomout_paper)"),),
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="baseline-zoomout",
        doc=(
            "One per pair and preset, both directions. ZoomOut (pyFM). `baseline-zoomout.h5` (method zoomout, preset "
            "readme): pyFM's README quick start, 30x30 fitted with the orientation term, ZoomOut to 100. "
            "`baseline-zoomout_unit.h5` (method zoomout_unit, preset readme_unit): the same on both shapes scaled to unit area. "
            "`baseline-zoomout_paper.h5` (method zoomout_paper, preset paper): WKS-fitted 4x4 refined to 50x50."
        ),
        fields=DENSE_MAP_FIELDS,
        attrs=(("seconds_ab", "time of the A->B map"), ("seconds_ba", "time of the B->A map"),
               ("preset", "readme, readme_unit or paper (nssm.baselines.zoomout.ZOOMOUT_PRESETS)"),
               ("configuration_json", "the preset's preprocess, fit and zoomout_refine arguments, then TriMesh's")),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> None:
    from nssm.baselines.zoomout import ZOOMOUT_PRESETS, zoomout_maps
    intake_a, intake_b = inputs["intake_a"], inputs["intake_b"]
    preset = ctx.options["preset"]
    import json

    from nssm.artifact import read_artifact, write_artifact

    a = read_artifact(intake_a, "intake")
    b = read_artifact(intake_b, "intake")
    result = zoomout_maps(a["vertices"], a["faces"], b["vertices"], b["faces"], preset)
    arrays = {k: v for k, v in result.items() if k.startswith("map_")}
    write_artifact(
        out, "baseline-zoomout", arrays, params={**params, "preset": preset},
        inputs={"intake_a": intake_a, "intake_b": intake_b},
        attrs={"seconds_ab": result["seconds_ab"], "seconds_ba": result["seconds_ba"], "preset": preset,
               "configuration_json": json.dumps(ZOOMOUT_PRESETS[preset])},
        code_fingerprint=ctx.fingerprint, clock=ctx.clock,
    )
