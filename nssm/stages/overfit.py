"""overfit (per pair and side, with distill_map.surface: neural; writes overfit-fA or overfit-fB): the
neural surface f_A: square -> A (or f_B), a residual MLP overfitted to the side's seamless cut+SLIM layout (position, normal and seam-twin losses), with its fidelity
report. Checkpoints beside the output; a killed run resumes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np

from nssm.layout import Field, Layout
from nssm.config import typed_params
from nssm.cli import Context, Option, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="overfit", section="overfit", inputs={"cut": "cut-slim artifact of the side"}, outputs={"out": "overfit-fA / overfit-fB artifact (.h5)"},
    options=(Option("--side", choices=["A", "B"], required=True, help="which shape of the pair: A writes overfit-fA, B overfit-fB"),),
    doc=__doc__,
)

LAYOUTS = tuple(
    Layout(
        stage=f"overfit-f{side}",
        doc=(
            f"One per pair (`overfit-f{side}.h5`, only with `distill_map.surface: neural`). The neural surface "
            f"f_{side}: [-1,1]^2 -> {side}, a residual MLP overfitted to cut-slim-{side}'s layout (position, "
            "normal and seam-twin losses), its loss curves and its fidelity. Distances are in units of "
            "sqrt(area) (xyz of cut-slim has area 4)."
        ),
        fields=(
            Field("weights", "float32", ("p",), "parameters of f, flattened in module order"),
            Field("loss_position", "float64", ("it",), "squared position error per iteration"),
            Field("loss_normal", "float64", ("it",), "squared normal error per iteration"),
            Field("loss_seam", "float64", ("it",), "squared seam-twin error per iteration"),
            Field("loss_total", "float64", ("it",), "weighted total per iteration"),
            Field("check_error", "float64", ("c",), "validation position error at each check"),
            Field("check_iteration", "int64", ("c",), "iteration of each check"),
        ),
        attrs=(
            ("side", "A or B"),
            ("config_json", "NeuralSurfaceConfig, to rebuild f from weights"),
            ("fidelity_json", "position / surface / normal / seam errors (mean, max) of the trained f"),
            ("iterations", "iterations run"),
            ("stopped_early", "the validation error reached early_stop_error"),
            ("train_seconds", "seconds of the training loop"),
            ("device", "where the loop ran: cpu or cuda:N (the config key device)"),
        ),
    )
    for side in ("A", "B")
)


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> dict:

    cut_path, side = inputs["cut"], ctx.options["side"]
    threads = ctx.threads
    import torch

    from nssm.accel import device_name, torch_device
    from nssm.artifact import read_artifact, write_artifact
    from nssm.maps.neural_surface import NeuralSurfaceError, SurfaceSamples, fidelity_report, overfit

    torch.set_num_threads(threads)
    cut = read_artifact(cut_path, "cut-slim")
    if cut.attrs["side"] != side:
        raise NeuralSurfaceError(f"{cut_path} is the cut of side {cut.attrs['side']}, not {side}: pass cut-slim-{side}.h5")
    samples = SurfaceSamples(cut["uv"], cut["faces"], cut["xyz"])
    # Beside the artifact and not owned by Snakemake: a killed job resumes from it.
    checkpoint = ctx.checkpoint_path(out)
    device = torch_device(ctx.device)
    result = overfit(samples, surface_config(params), overfit_params(params), seed=params["seed"],
                     checkpoint_path=checkpoint, device=device)
    fidelity = fidelity_report(result.model, samples, seed=params["seed"])
    weights = torch.nn.utils.parameters_to_vector(result.model.parameters()).detach().numpy().astype(np.float32)
    arrays = {f"loss_{k}": result.losses[k] for k in ("position", "normal", "seam", "total")}
    arrays.update(weights=weights, check_error=result.losses["check_error"], check_iteration=result.check_iterations)
    write_artifact(
        out, f"overfit-f{side}", arrays, params=params, seed=params["seed"], inputs={"cut": cut_path},
        attrs={"side": side, "config_json": json.dumps(dataclasses.asdict(result.config)),
               "fidelity_json": json.dumps(fidelity), "iterations": int(result.iterations),
               "stopped_early": bool(result.stopped_early), "train_seconds": float(result.seconds),
               "device": device_name(device)},
        code_fingerprint=ctx.fingerprint, clock=ctx.clock,
    )
    checkpoint.unlink(missing_ok=True)
    log.info("f_%s after %d iterations (%.0f s): position error mean %.4f max %.4f, surface mean %.4f, "
             "normal %.1f deg, seam mean %.4f (units of sqrt(area))", side, result.iterations, result.seconds,
             fidelity["position_mean"], fidelity["position_max"], fidelity["surface_mean"],
             fidelity["normal_mean_deg"], fidelity["seam_mean"])
    return fidelity


def surface_config(params: dict):
    from nssm.maps.neural_surface import NeuralSurfaceConfig

    return typed_params(NeuralSurfaceConfig, params)


def overfit_params(params: dict):
    from nssm.maps.neural_surface import OverfitParams

    return typed_params(OverfitParams, params)
