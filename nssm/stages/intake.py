"""intake (per shape): read a mesh (OFF, OBJ, PLY, STL or SHREC'19 .mat), validate it, apply the safe
repairs the parameters allow (each recorded), normalise it (longest bounding-box side 1, centred,
+Y up; a person lying down stood up, ``intake.upright``) and write the intake artifact. A mesh that cannot
be used is refused with the file, the defect and what to do.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from nssm.layout import Field, Layout
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="intake", section="intake", inputs={"mesh": "input mesh file (.off, .obj, .ply, .stl, .mat)"}, outputs={"out": "intake artifact (.h5)"},
    optional_inputs={"reference": "intake artifact of the shape to stand like (up_axis match; the workflow passes "
                                  "the shape this one is first paired with, see docs/config.md)"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="intake",
        doc=(
            "One per shape. The validated, repaired and normalised mesh every later stage uses: "
            "longest bounding-box side 1, bounding-box centre at the origin, +Y up. "
            "`[normalised, 1] = transform @ [input, 1]` (a rotation of the up axis onto +Y, a uniform scale and a "
            "translation); `transform_inverse` maps results back to the user's coordinates."
        ),
        fields=(
            Field("vertices", "float64", ("n", 3), "normalised vertex positions"),
            Field("faces", "int64", ("m", 3), "0-based triangles, outward-oriented"),
            Field("input_vertex_index", "int64", ("n",), "for each vertex, its 0-based index in the input file (-1 if a repair added it)"),
            Field("input_face_index", "int64", ("m",), "for each face, its 0-based index in the input file (-1 if hole filling added it)"),
            Field(
                "vertex_from_input",
                "int64",
                ("n_input",),
                "for each vertex of the input file, its index here, or -1 if it was removed; "
                "merged duplicates point to the kept copy",
            ),
            Field("transform", "float64", (4, 4), "homogeneous map from input coordinates to normalised ones"),
            Field("transform_inverse", "float64", (4, 4), "homogeneous map from normalised back to input coordinates"),
        ),
        attrs=(
            ("source_path", "the mesh file read"),
            ("source_sha256", "its checksum"),
            ("area", "surface area after normalisation"),
            ("C", "sqrt(4 / area): the factor that gives the cut mesh the area of the square [-1,1]^2"),
            ("scale", "the uniform scale of the normalisation"),
            ("repairs_json", "list of repairs applied, each {repair, count, detail}"),
            ("report_input_json", "topology report of the file as read"),
            ("report_json", "topology report of the result (closed, one component, genus 0)"),
            ("up_axis", "the input axis rotated onto +Y (intake.up_axis, with auto and match resolved)"),
            ("up_axis_rule", "configured, auto (the longest side) or match (the axis that fits the reference best)"),
            ("up_axis_reference", "match only: the reference intake artifact ('' otherwise)"),
            ("up_axis_scores_json", "match only: joint best buddies with the reference for each signed axis"),
            ("upright_rule", "intake.upright resolved: pose or off"),
            ("upright_turned", "the shape was turned to stand the person up (intake.upright)"),
            ("upright_axis_json", "the body's feet-to-head axis the pose model found, in the coordinates after "
                                  "up_axis (null: no person, or not both ends found, or upright off)"),
            ("upright_tilt_deg", "that axis' angle from +Y in degrees (NaN without one)"),
            ("upright_median_score", "the pose model's median score over the views it read (0 when off)"),
            ("upright_n_usable", "its usable landmarks (0 when off)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context):
    """Read ``mesh_path``, run :func:`intake_mesh`, write the ``intake`` artifact to ``out``."""
    from nssm.data.intake import InputMeshError, intake_mesh, stand_up_a_person
    mesh_path = inputs["mesh"]
    import json

    import os
    from pathlib import Path

    from nssm.artifact import file_sha256, read_artifact, write_artifact
    from nssm.data.meshio import read_mesh

    out, mesh = Path(out), Path(mesh_path)
    if out.resolve() == mesh.resolve() or (out.exists() and mesh.exists() and os.path.samefile(out, mesh)):
        raise InputMeshError(mesh_path, "the output path is the input mesh itself: writing the artifact would "
                             "overwrite it", "give --out another path (the workflow writes "
                             "results/<dataset>/shapes/<shape>/intake.h5)")
    V, F = read_mesh(mesh_path)
    reference = inputs.get("reference")
    ref_mesh = None
    if reference is not None:
        ref = read_artifact(reference, "intake", fields=["vertices", "faces"])
        ref_mesh = (ref["vertices"], ref["faces"])
    result = intake_mesh(V, F, mesh_path, params, reference=ref_mesh)
    result, upright = stand_up_a_person(result, params, ctx.repo, ctx.threads)
    write_artifact(
        out,
        "intake",
        {
            "vertices": result.vertices,
            "faces": result.faces,
            "input_vertex_index": result.input_vertex_index,
            "input_face_index": result.input_face_index,
            "vertex_from_input": result.vertex_from_input,
            "transform": result.transform,
            "transform_inverse": np.linalg.inv(result.transform),
        },
        params=params,
        inputs={"mesh": mesh_path, **({"reference": reference} if reference is not None else {})},
        attrs={
            "source_path": str(mesh_path),
            "source_sha256": file_sha256(mesh_path),
            "area": result.area,
            "C": result.C,
            "scale": result.scale,
            "repairs_json": json.dumps(result.repairs),
            "report_input_json": json.dumps(result.report_input),
            "report_json": json.dumps(result.report),
            "up_axis": result.up_axis,
            "up_axis_rule": result.up_axis_rule,
            "up_axis_reference": str(reference) if reference is not None and result.up_axis_rule == "match" else "",
            "up_axis_scores_json": json.dumps(result.up_axis_scores),
            **upright,
        },
        code_fingerprint=ctx.fingerprint,
        clock=ctx.clock,
    )
    log.info(
        "%s: %d vertices, %d faces, %d repairs, area %.4f -> %s",
        mesh_path, len(result.vertices), len(result.faces), len(result.repairs), result.area, out,
    )
    return result

