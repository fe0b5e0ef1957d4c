"""export-map (per pair): the pair's final map in the input files' own numbering, as files a user can
open: map_A_to_B.txt / map_B_to_A.txt (per input vertex: face of the other input file and barycentrics),
map_A_to_B.vts / map_B_to_A.vts (nearest vertex, 1-based), map.npz (the same arrays) and README.txt.
"""

from __future__ import annotations

import logging
from pathlib import Path


from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="export-map", section=None, inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "map": "artifact holding the final dense maps (refine-map, or distill-map)", "mesh_a": "A's input mesh file (the one intake read)", "mesh_b": "B's input mesh file"}, outputs={"out_dir": "folder for the exported files"},
    options=(Option("--map-stage", default="refine-map", help="stage that wrote --map (refine-map or distill-map)"),),
    doc=__doc__,
)


def run(inputs: dict, out: Path, params: dict, ctx: Context):
    """Read the pair's final map, both intake artifacts and both input files; write the export folder."""
    from nssm.errors import DatasetError
    from nssm.maps.export import IntakeIndex, to_input_numbering, write_export
    intake_a, intake_b, map_path = inputs["intake_a"], inputs["intake_b"], inputs["map"]
    mesh_a, mesh_b, out_dir, map_stage = inputs["mesh_a"], inputs["mesh_b"], out, ctx.options["map_stage"]
    from nssm.artifact import file_sha256, read_artifact
    from nssm.data.meshio import read_mesh

    a = read_artifact(intake_a, "intake")
    b = read_artifact(intake_b, "intake")
    m = read_artifact(map_path, map_stage, fields=["map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary"])
    meshes = []
    for side, mesh, art in (("A", mesh_a, a), ("B", mesh_b, b)):
        recorded = art.attrs.get("source_sha256")
        if recorded and file_sha256(mesh) != recorded:
            raise DatasetError(f"{mesh}: the mesh file changed since intake made {art.path} -- rerun intake "
                               "(snakemake reruns it when the file is newer)")
        meshes.append(read_mesh(mesh))
    (VA, FA), (VB, FB) = meshes
    ia, ib = IntakeIndex.of(a), IntakeIndex.of(b)
    try:
        ab = to_input_numbering(m["map_ab_face"], m["map_ab_bary"], ia, ib, VB, FB)
        ba = to_input_numbering(m["map_ba_face"], m["map_ba_bary"], ib, ia, VA, FA)
    except DatasetError as exc:
        raise DatasetError(f"{map_path}: {exc}") from None
    write_export(out_dir, ab, ba, mesh_a, mesh_b, map_path)
    log.info("exported %s -> %s and back to %s (input numbering): %d + %d vertices removed by intake, "
             "%d + %d images moved off faces hole filling added, %d + %d projected off decimated faces", mesh_a, mesh_b,
             out_dir, ab.n_removed, ba.n_removed, ab.n_snapped, ba.n_snapped, ab.n_projected, ba.n_projected)
    return ab, ba
