"""A shape cut through its three cones and laid out seamlessly on the square: what cut-slim stores, as
a function (cut-slim runs it once per side; refine-map again for B with B's cones moved to the images of
A's, see :mod:`nssm.stages.refine_map`)."""

from __future__ import annotations

import logging

import numpy as np

from nssm.param.cut import CutError, cut_to_square
from nssm.param.slim import ParameterisationError, parameterise, tutte_start_flips

log = logging.getLogger(__name__)


def square_layout(V, F, cones, centre: int, *, slim_max_iterations: int, slim_rel_tol: float, slim_soft_p: float,
                  tutte_reweight_iterations: int, guide=None) -> tuple[dict, float, dict]:
    """Cut ``(V, F)`` through ``cones`` (3 vertex ids; ``centre`` indexes the centre one; the paths where
    ``guide``, a :class:`nssm.param.cut.CutGuide`, puts them) and lay it out with SLIM. Returns the cut-slim arrays (``uv``, ``xyz`` scaled to area 4, ``faces``, ``vertex_origin``,
    ``boundary``, ``corners``, ``twins``, ``twin_pivot``, ``twin_angle``), the scale ``C`` and SLIM's report.
    Raises :class:`nssm.param.cut.CutError` or :class:`nssm.param.slim.ParameterisationError`."""
    cut = cut_to_square(V, F, cones, centre, guide)
    param = parameterise(cut, max_iters=slim_max_iterations, rel_tol=slim_rel_tol, soft_p=slim_soft_p,
                         tutte_reweight_iterations=tutte_reweight_iterations)
    arrays = {
        "uv": np.asarray(param.uv, dtype=np.float64),
        "xyz": np.asarray(cut.V, dtype=np.float64) * param.scale,
        "faces": np.asarray(cut.F, dtype=np.int64),
        "vertex_origin": np.asarray(cut.vertex_origin, dtype=np.int64),
        "boundary": np.asarray(cut.boundary, dtype=np.int64),
        "corners": np.asarray(cut.corners, dtype=np.int64),
        "twins": np.asarray(cut.twins, dtype=np.int64),
        "twin_pivot": np.asarray(cut.twin_pivot, dtype=np.float64),
        "twin_angle": np.asarray(cut.twin_angle, dtype=np.float64),
    }
    return arrays, float(param.scale), param.report.as_dict()


def layout_check(V, F, cones, centre: int, tutte_reweight_iterations: int = 10):
    """None if the shortest-path cut through ``cones`` can be started by Tutte (flip-free, what cut-slim needs before
    SLIM), else the reason. Cut-slim tries the matched cut on side B first and falls back to this one."""
    try:
        cut = cut_to_square(V, F, cones, centre)
    except CutError as e:
        return f"cut: {e}"
    flips = tutte_start_flips(cut, tutte_reweight_iterations)
    return f"{flips} flipped or degenerate triangles in the Tutte start" if flips else None


def slim_kwargs(params: dict) -> dict:
    """:func:`square_layout`'s keyword arguments from cut-slim's parameters (the stage's, or an artifact's)."""
    return {k: params[k] for k in ("slim_max_iterations", "slim_rel_tol", "slim_soft_p", "tutte_reweight_iterations")}


def guided_square_layout(V, F, cones, centre: int, guide, slim: dict):
    """:func:`square_layout` with the cut along ``guide`` (None: shortest paths); where the guided cut cannot
    be laid out, the shortest-path cut instead (before :func:`nssm.param.cut.without_chords`, 4 of the 12
    guided FAUST cuts of rows 0-11 could not be). Returns its arrays, scale and report, and how the cut was
    chosen: ``shortest``, ``matches``, or ``shortest (guided cut failed: ...)``. ``slim``: :func:`slim_kwargs`."""
    if guide is not None:
        try:
            return (*square_layout(V, F, cones, centre, guide=guide, **slim), "matches")
        except (CutError, ParameterisationError) as e:
            log.warning("the guided cut could not be laid out (%s): cutting along shortest paths instead", e)
            return (*square_layout(V, F, cones, centre, **slim), f"shortest (guided cut failed: {e})")
    return (*square_layout(V, F, cones, centre, **slim), "shortest")


def guide_kwargs(params: dict) -> dict:
    """:func:`nssm.param.cut.matched_cut_guide`'s keyword arguments from cut-slim's parameters."""
    return {"select_radius": params["guide_select_radius"], "tube_radius": params["guide_tube_radius"],
            "floor": params["guide_floor"], "neighbours": params["guide_neighbours"]}
