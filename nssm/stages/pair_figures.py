"""figures (per pair; a reporting step, not a pipeline stage): the pictures to check first when a map
looks wrong. Writes into --out-dir: cones_cut_A.png / cones_cut_B.png (front render with the three
cones, same colour for corresponding cones, the centre a star, and the two cut paths), uv_A.png /
uv_B.png (cut-slim layout, corners a, b, c, b'), transfer.png and transfer_A.ply / transfer_B.ply
(A coloured by position, B by those colours pulled back through the B->A map).
"""

from __future__ import annotations

import logging
from pathlib import Path


from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="pair-figures", section=None, inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "cones": "cone-selection artifact", "cut_a": "cut-slim artifact of A", "cut_b": "cut-slim artifact of B", "map": "our final map: refine-map (or distill-map) artifact"}, outputs={"out_dir": "folder for the figure files (created if missing)"},
    options=(
        Option("--resolution", type=int, default=512, help="render side in pixels (default 512)"),
        Option("--yfov-deg", type=float, default=5.0, help="vertical field of view of the renders (default 5)"),
        Option("--camera-distance", type=float, default=15.0, help="camera distance (default 15)"),
    ),
    doc=__doc__,
)


def run(inputs: dict, out: Path, params: dict, ctx: Context):
    """Read the pair's artifacts (checked by :func:`nssm.artifact.read_artifact`) and write the figures."""
    from nssm.report.figures import pair_figures
    intake_a_path, intake_b_path, cones_path = inputs["intake_a"], inputs["intake_b"], inputs["cones"]
    cut_a_path, cut_b_path, map_path, out_dir = inputs["cut_a"], inputs["cut_b"], inputs["map"], out
    resolution, yfov_deg, camera_distance = (ctx.options[k] for k in ("resolution", "yfov_deg", "camera_distance"))
    from nssm.artifact import read_artifact

    mesh = ["vertices", "faces"]
    cut = ["uv", "faces", "vertex_origin", "boundary", "corners"]
    intake_a = read_artifact(intake_a_path, "intake", mesh)
    intake_b = read_artifact(intake_b_path, "intake", mesh)
    cones = read_artifact(cones_path, "cone-selection", ["vertices_a", "vertices_b"])
    cut_a = read_artifact(cut_a_path, "cut-slim", cut)
    cut_b = read_artifact(cut_b_path, "cut-slim", cut)
    # our final map: refine-map's where it ran, else distill-map's (both carry the dense maps)
    map_stage = "refine-map" if Path(map_path).name.startswith("refine-map") else "distill-map"
    dense = read_artifact(map_path, map_stage, ["map_ba_face", "map_ba_bary"])
    cone_arrays = {"vertices_a": cones["vertices_a"], "vertices_b": cones["vertices_b"], "centre": cones.attrs["centre"]}
    names = (Path(intake_a_path).parent.name, Path(intake_b_path).parent.name)
    written = pair_figures(out_dir, intake_a.arrays, intake_b.arrays, cone_arrays, cut_a.arrays, cut_b.arrays,
                           dense.arrays, resolution=resolution, yfov_deg=yfov_deg, camera_distance=camera_distance,
                           names=names)
    log.info("wrote %d figure files to %s", len(written), out_dir)
    return written
