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
    from nssm.param.cut import CutError
    from nssm.param.square import slim_kwargs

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
        guide = guide_from_matches(read_artifact(inputs["intake_a"], "intake", fields=["vertices", "faces"]), mesh,
                                   cones["vertices_a"], centre, read_artifact(inputs["matches"], "lift-matches"), params)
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


def guided_square_layout(V, F, cones, centre: int, guide, slim: dict):
    """:func:`nssm.param.square.square_layout` with the cut along ``guide`` (None: shortest paths); where
    the guided cut cannot be laid out (SLIM and Tutte crush a part of it: 3 of the 12 FAUST rows 0-11), the
    shortest-path cut instead. Returns its arrays, scale and report, and how the cut was chosen
    (``shortest``, ``matches``, or ``shortest (guided cut failed: ...)``)."""
    from nssm.param.cut import CutError
    from nssm.param.slim import ParameterisationError
    from nssm.param.square import square_layout

    if guide is not None:
        try:
            return (*square_layout(V, F, cones, centre, guide=guide, **slim), "matches")
        except (CutError, ParameterisationError) as e:
            log.warning("the guided cut could not be laid out (%s): cutting along shortest paths instead", e)
            arrays, scale, report = square_layout(V, F, cones, centre, **slim)
            return arrays, scale, report, f"shortest (guided cut failed: {e})"
    return (*square_layout(V, F, cones, centre, **slim), "shortest")


def guide_from_matches(mesh_a, mesh_b, cones_a, centre: int, matches, params: dict):
    """The :class:`nssm.param.cut.CutGuide` of B's cut: the matched images of A's cut paths
    (:func:`nssm.param.cut.matched_cut_guide`) with cut-slim's guide settings."""
    from nssm.geometry.triangles import barycentric_interpolate
    from nssm.param.cut import matched_cut_guide

    VA, FA, VB, FB = mesh_a["vertices"], mesh_a["faces"], mesh_b["vertices"], mesh_b["faces"]
    src = barycentric_interpolate(VA, FA, matches["src_face"], matches["src_bary"])
    tgt = barycentric_interpolate(VB, FB, matches["tgt_face"], matches["tgt_bary"])
    return matched_cut_guide(VA, FA, cones_a, centre, src, tgt, VB, FB, **guide_settings(params))


def guide_settings(params: dict) -> dict:
    """:func:`nssm.param.cut.matched_cut_guide`'s keyword arguments from cut-slim's parameters."""
    return {"select_radius": params["guide_select_radius"], "tube_radius": params["guide_tube_radius"],
            "floor": params["guide_floor"], "neighbours": params["guide_neighbours"]}

