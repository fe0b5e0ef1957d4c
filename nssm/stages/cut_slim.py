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
    optional_inputs={"intake_a": "side B with guide_b: matches: the intake artifact of A",
                     "matches": "side B with guide_b: matches: the lift-matches artifact of the pair"},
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
            ("guide", "how the cut paths were chosen: `shortest` (side A, or guide_b: none), `matches` (side B "
                      "along the matched images of A's cut paths), or `shortest (guided cut failed: ...)`"),
            ("guide_points", "JSON [n0, n1]: guide points of the two cut paths (guide `matches`)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context):
    from nssm.artifact import read_artifact, write_artifact
    from nssm.param.cut import CutError, matched_cut_guide
    from nssm.param.square import guide_kwargs, guided_square_layout, slim_kwargs

    intake_path, cones_path, side = inputs["intake"], inputs["cones"], ctx.options["side"]

    guided = side == "B" and params["guide_b"] == "matches"
    missing = [f"--{role.replace('_', '-')}" for role in ("intake_a", "matches") if guided and role not in inputs]
    if missing:
        raise CutError(f"cut_slim.guide_b is 'matches': side B needs {' and '.join(missing)} (A's intake and the "
                       "pair's lift-matches artifact), or set cut_slim.guide_b: none")
    mesh = read_artifact(intake_path, "intake", fields=["vertices", "faces"])
    cones = read_artifact(cones_path, "cone-selection")
    cone_vertices = cones["vertices_a"] if side == "A" else cones["vertices_b"]
    centre = int(cones.attrs["centre"])
    recorded = {"intake": intake_path, "cones": cones_path}
    guide, guide_attrs = None, {}
    if guided:
        recorded.update(intake_a=inputs["intake_a"], matches=inputs["matches"])
        mesh_a = read_artifact(inputs["intake_a"], "intake", fields=["vertices", "faces"])
        guide = matched_cut_guide(mesh_a["vertices"], mesh_a["faces"], cones["vertices_a"], centre,
                                  read_artifact(inputs["matches"], "lift-matches"), mesh["vertices"], mesh["faces"],
                                  **guide_kwargs(params))
        guide_attrs = {"guide_points": json.dumps([len(guide.points0), len(guide.points1)])}
        log.info("side B: cut along the matched images of A's cut paths (%d and %d guide points)",
                 len(guide.points0), len(guide.points1))
    arrays, scale, report, how = guided_square_layout(mesh["vertices"], mesh["faces"], cone_vertices, centre, guide,
                                                      slim_kwargs(params))
    guide_attrs["guide"] = how
    write_artifact(out, "cut-slim", arrays, params=params, inputs=recorded,
                   attrs={"side": side, "C": scale, "centre": centre,
                          "cones": json.dumps(np.asarray(cone_vertices).tolist()),
                          "n_flipped": int(report["n_flipped"]), "fallback": bool(report["fallback"]),
                          "report_json": json.dumps(report, default=float), **guide_attrs},
                   code_fingerprint=ctx.fingerprint, clock=ctx.clock)
    log.info("side %s: %d cut vertices, %d flipped, SLIM %d iterations, fallback %s, symmetric Dirichlet %.3g",
             side, len(arrays["uv"]), report["n_flipped"], report["slim_iterations"], report["fallback"],
             report["symmetric_dirichlet"])
    return report

