"""cut-slim (per pair, for A and for B): cut through the cones to a disk and map it seamlessly onto the
square [-1,1]^2 with SLIM.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from nssm.layout import Field, Layout
from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="cut-slim", section="cut_slim", inputs={"intake": "intake artifact of the shape", "cones": "cone-selection artifact of the pair"}, outputs={"out": "cut-slim artifact (.h5)"},
    options=(Option("--side", choices=["A", "B"], required=True, help="which shape of the pair (A = source)"),),
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="cut-slim",
        doc=(
            "One per pair and side (`cut-slim-A.h5`, `cut-slim-B.h5`). The mesh cut through the cones into a disk "
            "(face order kept: face i is face i of the intake mesh) and its flip-free seamless parameterisation "
            "onto [-1,1]^2: cone0 at (-1,1), cone1 at (1,-1), the centre at (1,1) and (-1,-1); top <-> left glued by "
            "rotation about (-1,1), right <-> bottom about (1,-1). `uv[twins[:,1]] = R(twin_angle)(uv[twins[:,0]] - "
            "twin_pivot) + twin_pivot`."
        ),
        fields=(
            Field("uv", "float64", ("n_cut", 2), "parameter of each cut vertex"),
            Field("xyz", "float64", ("n_cut", 3), "3D position, scaled by C = sqrt(4/area) (area 4)"),
            Field("faces", "int64", ("m", 3), "faces in cut-vertex ids, in intake face order"),
            Field("vertex_origin", "int64", ("n_cut",), "intake vertex of each cut vertex"),
            Field("boundary", "int64", ("b",), "boundary loop, counter-clockwise"),
            Field("corners", "int64", (4,), "cut vertices at (-1,1), (1,1), (1,-1), (-1,-1)"),
            Field("twins", "int64", ("t", 2), "boundary copies of the same vertex"),
            Field("twin_pivot", "float64", ("t", 2), "rotation centre relating each twin pair"),
            Field("twin_angle", "float64", ("t",), "rotation angle (radians)"),
        ),
        attrs=(
            ("side", "A or B"),
            ("C", "the scale sqrt(4/area) applied to xyz"),
            ("centre", "which of the cones sits at the centre of the square's cut (cone-selection's `centre`)"),
            ("cones", "JSON list of this side's cone vertices (intake numbering)"),
            ("n_flipped", "flipped UV triangles (always 0: the stage refuses otherwise)"),
            ("fallback", "SLIM was replaced by the Tutte layout"),
            ("report_json", "checks and distortion statistics (area, conformal), SLIM energy per iteration"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context):

    intake_path, cones_path, side = inputs["intake"], inputs["cones"], ctx.options["side"]
    from nssm.artifact import read_artifact, write_artifact
    from nssm.param.square import slim_kwargs, square_layout

    mesh = read_artifact(intake_path, "intake", fields=["vertices", "faces"])
    cones = read_artifact(cones_path, "cone-selection")
    cone_vertices = cones["vertices_a"] if side == "A" else cones["vertices_b"]
    centre = int(cones.attrs["centre"])
    arrays, scale, report = square_layout(mesh["vertices"], mesh["faces"], cone_vertices, centre, **slim_kwargs(params))
    write_artifact(out, "cut-slim", arrays, params=params, inputs={"intake": intake_path, "cones": cones_path},
                   attrs={"side": side, "C": scale, "centre": centre,
                          "cones": json.dumps(np.asarray(cone_vertices).tolist()),
                          "n_flipped": int(report["n_flipped"]), "fallback": bool(report["fallback"]),
                          "report_json": json.dumps(report, default=float)},
                   code_fingerprint=ctx.fingerprint, clock=ctx.clock)
    log.info("side %s: %d cut vertices, %d flipped, SLIM %d iterations, fallback %s, symmetric Dirichlet %.3g",
             side, len(arrays["uv"]), report["n_flipped"], report["slim_iterations"], report["fallback"],
             report["symmetric_dirichlet"])
    return report

