"""distill-map (per pair): the seamless map h of the square distilled from the fuzzy matches (L1
matches, fold, cones, seamless boundary, Jacobian smoothness; outliers dropped as it goes), and the
final dense maps A -> B and B -> A. Checkpoints beside the output; a killed run resumes.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from nssm.layout import DENSE_MAP_FIELDS, MAP_STAT_ATTRS, Field, Layout, loss_fields
from nssm.config import typed_params
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="distill-map", section="distill_map", inputs={"cut_a": "cut-slim artifact of A", "cut_b": "cut-slim artifact of B", "matches": "lift-matches artifact of the pair"}, outputs={"out": "distill-map artifact (.h5)"},
    optional_inputs={"surface_a": "overfit-fA artifact (surface: neural with neural_smoothness: surface_map)", "surface_b": "overfit-fB artifact (surface: neural only)"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="distill-map",
        doc=(
            "One per pair. The seamless map h of the square, distilled from the fuzzy matches against B's exact "
            "piecewise-linear parameterisation (surface: pl) or B's neural surface (surface: neural, attr `surface`), "
            "and the final dense maps (always through the exact layouts): A -> B is P_B o h o P_A^-1 "
            "(each vertex of A through h, warped into the square, located in B's layout); B -> A pulls B's vertices "
            "back through A's mapped triangles. Loss curves are per iteration (unweighted terms; total weighted)."
        ),
        fields=DENSE_MAP_FIELDS + (
            *loss_fields(optional=False),
            Field("remaining_matches", "bool", ("k",), "matches kept after the outlier drops"),
            Field("mapped_uv_a", "float64", ("n_cut_a", 2), "h of every cut vertex of A (before the warp)"),
            Field("h_weights", "float32", ("p",), "parameters of h, flattened in module order"),
        ),
        attrs=(
            *MAP_STAT_ATTRS,
            ("surface", "what h was distilled against: pl or neural"),
            ("iterations", "iterations run"),
            ("train_seconds", "seconds of the training loop"),
            ("device", "where the loop ran: cpu or cuda:N (the config key device)"),
            ("h_config_json", "MapNet configuration, to rebuild h from h_weights"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> dict:
    import torch

    from nssm.accel import device_name, torch_device
    from nssm.artifact import read_artifact, write_artifact
    from nssm.maps.distill import distill, read_cut_side, result_arrays

    surface_a, surface_b = inputs.get("surface_a"), inputs.get("surface_b")
    surfaces = neural_surfaces(params, surface_a, surface_b)
    torch.set_num_threads(ctx.threads)
    cut_a, art_a = read_cut_side(inputs["cut_a"])
    cut_b, art_b = read_cut_side(inputs["cut_b"])
    m = read_artifact(inputs["matches"], "lift-matches")
    matches = {k: m[k] for k in ("src_face", "src_bary", "tgt_face", "tgt_bary")}
    # Snakemake does not own the checkpoint, so it survives a killed job and the rerun resumes from it
    # (same result as an uninterrupted run with the same seed).
    checkpoint = ctx.checkpoint_path(out)
    device = torch_device(ctx.device)
    result = distill(cut_a, cut_b, matches, distill_params(params), seed=params["seed"], checkpoint_path=checkpoint,
                     surfaces=surfaces, device=device)
    arrays, stats = result_arrays(result, cut_a, cut_b, int(art_a["vertex_origin"].max()) + 1,
                                  int(art_b["vertex_origin"].max()) + 1)
    arrays["remaining_matches"] = np.asarray(result.remaining, dtype=bool)
    recorded = {"cut_a": inputs["cut_a"], "cut_b": inputs["cut_b"], "matches": inputs["matches"]}
    if surfaces:
        recorded["surface_b"] = surface_b
        if surfaces[0] is not None:
            recorded["surface_a"] = surface_a
    write_artifact(
        out, "distill-map", arrays, params=params, seed=params["seed"], inputs=recorded,
        attrs={**stats, "surface": params["surface"], "iterations": int(result.iterations),
               "train_seconds": float(result.seconds), "device": device_name(device),
               "h_config_json": json.dumps(result.model_config.__dict__)},
        code_fingerprint=ctx.fingerprint, clock=ctx.clock,
    )
    checkpoint.unlink(missing_ok=True)
    log.info("h after %d iterations (%.0f s): final match loss %.4f, %d matches kept, flipped %d, overlap %d",
             result.iterations, result.seconds, result.losses["matches"][-1], int(result.remaining.sum()),
             stats["n_flipped"], stats["n_overlap"])
    return stats


def distill_params(params: dict):
    from nssm.maps.distill import DistillParams

    return typed_params(DistillParams, params)


def neural_surfaces(params: dict, surface_a_path, surface_b_path):
    """``None`` for surface: pl; ``(f_A, f_B)`` frozen neural surfaces for surface: neural."""
    if params["surface"] == "pl":
        return None
    from nssm.maps.distill import SurfaceInputError

    need_a = params["neural_smoothness"] == "surface_map"
    if surface_b_path is None or (need_a and surface_a_path is None):
        raise SurfaceInputError(
            "distill_map.surface is neural: give the overfit-fB artifact (--surface-b)"
            + (" and, with neural_smoothness: surface_map, the overfit-fA artifact (--surface-a)" if need_a else "")
        )
    from nssm.maps.neural_surface import FrozenSurface
    from nssm.maps.neural_surface import read_surface

    f_a = FrozenSurface(read_surface(surface_a_path, "A")) if need_a else None
    return f_a, FrozenSurface(read_surface(surface_b_path, "B"))
