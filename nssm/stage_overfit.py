"""The overfit-fA / overfit-fB stages: a neural surface fitted to one side's cut+SLIM layout
(:mod:`nssm.neural_surface`), written with its loss curves and fidelity report."""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)


def surface_config(params: dict):
    from .neural_surface import NeuralSurfaceConfig

    return NeuralSurfaceConfig(hidden=params["hidden"], blocks=params["blocks"],
                               fourier_octaves=params["fourier_octaves"], grid_levels=params["grid_levels"],
                               grid_base=params["grid_base"], grid_max=params["grid_max"],
                               grid_features=params["grid_features"])


def overfit_params(params: dict):
    from .neural_surface import OverfitParams

    return OverfitParams(
        iterations=params["iterations"], batch=params["batch"], lr=params["lr"],
        normal_weight=params["normal_weight"], seam_weight=params["seam_weight"],
        check_every=params["check_every"], early_stop_error=params["early_stop_error"],
        checkpoint_every=params["checkpoint_every"],
    )


def run_overfit(cut_path, out_path, side: str, params: dict, threads: int = 1, code_fingerprint: str = "") -> dict:
    import torch

    from .artifact import StageClock, read_artifact, write_artifact
    from .neural_surface import NeuralSurfaceError, SurfaceSamples, fidelity_report, overfit

    clock = StageClock()
    torch.set_num_threads(threads)
    cut = read_artifact(cut_path, "cut-slim")
    if cut.attrs["side"] != side:
        raise NeuralSurfaceError(f"{cut_path} is the cut of side {cut.attrs['side']}, not {side}: pass cut-slim-{side}.h5")
    samples = SurfaceSamples(cut["uv"], cut["faces"], cut["xyz"])
    # Beside the artifact and not owned by Snakemake: a killed job resumes from it.
    checkpoint = Path(out_path).with_name(Path(out_path).name + ".checkpoint")
    result = overfit(samples, surface_config(params), overfit_params(params), seed=params["seed"],
                     checkpoint_path=checkpoint)
    fidelity = fidelity_report(result.model, samples, seed=params["seed"])
    weights = torch.nn.utils.parameters_to_vector(result.model.parameters()).detach().numpy().astype(np.float32)
    arrays = {f"loss_{k}": result.losses[k] for k in ("position", "normal", "seam", "total")}
    arrays.update(weights=weights, check_error=result.losses["check_error"], check_iteration=result.check_iterations)
    write_artifact(
        out_path, f"overfit-f{side}", arrays, params=params, seed=params["seed"], inputs={"cut": cut_path},
        attrs={"side": side, "config_json": json.dumps(dataclasses.asdict(result.config)),
               "fidelity_json": json.dumps(fidelity), "iterations": int(result.iterations),
               "stopped_early": bool(result.stopped_early), "train_seconds": float(result.seconds)},
        code_fingerprint=code_fingerprint, clock=clock,
    )
    checkpoint.unlink(missing_ok=True)
    log.info("f_%s after %d iterations (%.0f s): position error mean %.4f max %.4f, surface mean %.4f, "
             "normal %.1f deg, seam mean %.4f (units of sqrt(area))", side, result.iterations, result.seconds,
             fidelity["position_mean"], fidelity["position_max"], fidelity["surface_mean"],
             fidelity["normal_mean_deg"], fidelity["seam_mean"])
    return fidelity


def read_surface(path, side: str):
    """The trained f of an overfit artifact as a :class:`nssm.neural_surface.NeuralSurface`."""
    from .artifact import read_artifact
    from .neural_surface import load_surface

    art = read_artifact(path, f"overfit-f{side}")
    return load_surface(art["weights"], json.loads(art.attrs["config_json"]))
