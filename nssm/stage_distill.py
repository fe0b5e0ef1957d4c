"""The distill-map stage: the seamless map h distilled from the fuzzy matches, and the final
dense maps P_B o h o P_A^-1 (A -> B) and its pull-back (B -> A), around :mod:`nssm.distill`.

``surface: pl`` (the default) maps against B's exact piecewise-linear parameterisation;
``surface: neural`` against the neural surface f_B of stage overfit-fB (f_A of overfit-fA enters the
smoothness term). Either way the final maps go through the exact piecewise-linear layouts.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from .errors import NssmError

log = logging.getLogger(__name__)



class SurfaceInputError(NssmError):
    """surface: neural without the neural-surface artifacts."""


LOSS_TERMS = ("matches", "fold", "cones", "seamless", "smooth", "total")


def read_cut_side(path):
    """A cut-slim artifact as a :class:`nssm.distill.CutSide`, and the artifact."""
    from .artifact import read_artifact
    from .distill import CutSide

    a = read_artifact(path, "cut-slim")
    side = CutSide(a["uv"], a["faces"], a["xyz"], a["vertex_origin"], a["twins"], a["twin_pivot"], a["twin_angle"])
    return side, a


def distill_params(params: dict):
    from .distill import DistillParams

    return DistillParams(
        n_iterations=params["iterations"], lr=params["lr"], warmup=params["warmup"], n_matches=params["n_matches"],
        n_domain=params["n_domain"], n_neighbours=params["n_neighbours"], neighbour_sigma=params["neighbour_sigma"],
        n_boundary=params["n_boundary"], w_matches=params["weight_matches"], w_fold=params["weight_fold"],
        w_cones=params["weight_cones"], w_seamless=params["weight_seamless"], w_smooth=params["weight_smooth"],
        outlier_every=params["outlier_every"], outlier_fraction=params["outlier_fraction"],
        match_weight_growth=params["match_weight_growth"], checkpoint_every=params["checkpoint_every"],
        smooth_on=params["neural_smoothness"],
    )


def _surfaces(params: dict, surface_a_path, surface_b_path):
    """``None`` for surface: pl; ``(f_A, f_B)`` frozen neural surfaces for surface: neural."""
    if params["surface"] == "pl":
        return None
    need_a = params["neural_smoothness"] == "surface_map"
    if surface_b_path is None or (need_a and surface_a_path is None):
        raise SurfaceInputError(
            "distill_map.surface is neural: give the overfit-fB artifact (--surface-b)"
            + (" and, with neural_smoothness: surface_map, the overfit-fA artifact (--surface-a)" if need_a else "")
        )
    from .neural_surface import FrozenSurface
    from .stage_overfit import read_surface

    f_a = FrozenSurface(read_surface(surface_a_path, "A")) if need_a else None
    return f_a, FrozenSurface(read_surface(surface_b_path, "B"))


def run_distill_map(cut_a_path, cut_b_path, matches_path, out_path, params: dict, threads: int = 1,
                    code_fingerprint: str = "", surface_a_path=None, surface_b_path=None) -> dict:
    import torch

    from .artifact import StageClock, read_artifact, write_artifact
    from .distill import distill, extract_maps

    clock = StageClock()
    surfaces = _surfaces(params, surface_a_path, surface_b_path)
    torch.set_num_threads(threads)
    cut_a, art_a = read_cut_side(cut_a_path)
    cut_b, art_b = read_cut_side(cut_b_path)
    m = read_artifact(matches_path, "lift-matches")
    matches = {k: m[k] for k in ("src_face", "src_bary", "tgt_face", "tgt_bary")}
    # The checkpoint sits beside the artifact; Snakemake does not own it, so it survives a killed
    # job and the rerun resumes from it (same result as an uninterrupted run with the same seed).
    checkpoint = Path(out_path).with_name(Path(out_path).name + ".checkpoint")
    result = distill(cut_a, cut_b, matches, distill_params(params), seed=params["seed"], checkpoint_path=checkpoint,
                     surfaces=surfaces)
    n_a = int(art_a["vertex_origin"].max()) + 1
    n_b = int(art_b["vertex_origin"].max()) + 1
    maps = extract_maps(result.model, cut_a, cut_b, n_a, n_b)
    weights = torch.nn.utils.parameters_to_vector(result.model.parameters()).detach().numpy().astype(np.float32)
    arrays = {k: maps[k] for k in ("map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary")}
    arrays.update({f"loss_{t}": np.asarray(result.losses[t], dtype=np.float64) for t in LOSS_TERMS})
    arrays["remaining_matches"] = np.asarray(result.remaining, dtype=bool)
    arrays["mapped_uv_a"] = np.asarray(maps["mapped_uv_a"], dtype=np.float64)
    arrays["h_weights"] = weights
    stats = {k: int(maps[k]) for k in ("n_flipped", "n_overlap", "n_unlocated", "n_warped")}
    write_artifact(
        out_path, "distill-map", arrays, params=params, seed=params["seed"],
        inputs={"cut_a": cut_a_path, "cut_b": cut_b_path, "matches": matches_path,
                **({"surface_b": surface_b_path} if surfaces else {}),
                **({"surface_a": surface_a_path} if surfaces and surfaces[0] is not None else {})},
        attrs={**stats, "surface": params["surface"], "iterations": int(result.iterations), "train_seconds": float(result.seconds),
               "h_config_json": json.dumps(result.model_config.__dict__)},
        code_fingerprint=code_fingerprint, clock=clock,
    )
    checkpoint.unlink(missing_ok=True)
    log.info("h after %d iterations (%.0f s): final match loss %.4f, %d matches kept, flipped %d, overlap %d",
             result.iterations, result.seconds, result.losses["matches"][-1], int(result.remaining.sum()),
             stats["n_flipped"], stats["n_overlap"])
    return stats
