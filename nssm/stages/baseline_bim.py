"""baseline-bim (per pair): Blended Intrinsic Maps from the results stored with the dataset (TOSCA
non-isometric: vtx_5k/maps/BIM.zip, BIM/<src>_<tgt>.map and BIM/<tgt>_<src>.map), translated to intake
numbering as dense maps the evaluate stage scores exactly like ours. Nothing is recomputed.
"""

from __future__ import annotations

import logging
from pathlib import Path


from nssm.layout import DENSE_MAP_FIELDS, Layout
from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="baseline-bim", section=None, inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "archive": "the dataset's BIM map archive (BIM.zip)"}, outputs={"out": "baseline-bim artifact (.h5)"},
    options=(Option("--src", required=True, help="source shape name (as in the archive's member names)"), Option("--tgt", required=True, help="target shape name")),
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="baseline-bim",
        doc=(
            "One per pair, only for datasets that ship BIM's dense maps (TOSCA non-isometric: "
            "`vtx_5k/maps/BIM.zip`). BIM's stored vertex maps `BIM/<src>_<tgt>.map` and `BIM/<tgt>_<src>.map`, "
            "translated from the mesh files' numbering to intake numbering, as dense maps onto vertices."
        ),
        fields=DENSE_MAP_FIELDS,
        attrs=(("src", "source shape"), ("tgt", "target shape"), ("members", "the archive members read")),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> None:
    from nssm.baselines.bim import bim_maps
    intake_a, intake_b, archive = inputs["intake_a"], inputs["intake_b"], inputs["archive"]
    src, tgt = ctx.options["src"], ctx.options["tgt"]
    from nssm.artifact import read_artifact, write_artifact

    a = read_artifact(intake_a, "intake")
    b = read_artifact(intake_b, "intake")
    arrays = bim_maps(archive, src, tgt, a, b)
    write_artifact(
        out, "baseline-bim", arrays, params=params,
        inputs={"intake_a": intake_a, "intake_b": intake_b, "archive": archive},
        attrs={"src": src, "tgt": tgt, "members": f"BIM/{src}_{tgt}.map BIM/{tgt}_{src}.map"},
        code_fingerprint=ctx.fingerprint, clock=ctx.clock,
    )
    log.info("BIM %s <-> %s read from %s", src, tgt, archive)
