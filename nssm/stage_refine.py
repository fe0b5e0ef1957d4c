"""The refine-map stage: ZoomOut started from our distilled map (:mod:`nssm.refine`), then a second
distillation of h, warm-started from distill-map's, with the refined vertex correspondences as its
matches, so the final map is seamless and bijective again (dense maps through the exact layouts,
as distill-map's).

Where the ground-truth-free check rejects both directions, the stage keeps distill-map's maps and
says so in the artifact (``refined`` false) and the log.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)


def refine_params(params: dict):
    from .refine import RefineParams

    return RefineParams(k_init=params["k_init"], k_final=params["k_final"], step=params["step"],
                        max_inv_increase=params["max_inv_increase"], max_displacement=params["max_displacement"])


def vertex_matches(vertex_ab: np.ndarray, vertex_ba: np.ndarray, FA: np.ndarray, FB: np.ndarray,
                   use_ab: bool = True, use_ba: bool = True) -> dict:
    """Matches (src on A, tgt on B, as face + one-hot barycentric) from vertex maps A -> B and B -> A."""
    from .metrics import vertex_map_to_dense

    nA, nB = len(vertex_ab), len(vertex_ba)
    src, tgt = [], []
    if use_ab:
        src.append(np.arange(nA)), tgt.append(np.asarray(vertex_ab, np.int64))
    if use_ba:
        src.append(np.asarray(vertex_ba, np.int64)), tgt.append(np.arange(nB))
    src, tgt = np.concatenate(src), np.concatenate(tgt)
    sf, sb = vertex_map_to_dense(src, nA, FA)
    tf, tb = vertex_map_to_dense(tgt, nB, FB)
    return {"src_face": sf, "src_bary": sb, "tgt_face": tf, "tgt_bary": tb}


def run_refine_map(intake_a_path, intake_b_path, cut_a_path, cut_b_path, distill_path, out_path, params: dict,
                   threads: int = 1, code_fingerprint: str = "", surface_b_path=None) -> dict:
    import torch

    from .artifact import StageClock, read_artifact, write_artifact
    from .distill import DistillParams, MapNetConfig, distill, extract_maps
    from .refine import refine_dense_maps
    from .stage_distill import LOSS_TERMS, SurfaceInputError, read_cut_side

    clock = StageClock()
    torch.set_num_threads(threads)
    a = read_artifact(intake_a_path, "intake")
    b = read_artifact(intake_b_path, "intake")
    d = read_artifact(distill_path, "distill-map")
    VA, FA, VB, FB = a["vertices"], a["faces"], b["vertices"], b["faces"]
    map_ab = (d["map_ab_face"], d["map_ab_bary"])
    map_ba = (d["map_ba_face"], d["map_ba_bary"])
    ref = refine_dense_maps(VA, FA, VB, FB, map_ab, map_ba, refine_params(params))
    refined = bool(ref["accepted_ab"] or ref["accepted_ba"])
    arrays = {"zoomout_vertex_ab": ref["vertex_ab"], "zoomout_vertex_ba": ref["vertex_ba"]}
    attrs = {k: ref[k] for k in ("accepted_ab", "accepted_ba", "reason_ab", "reason_ba", "inv_ab_before",
                                 "inv_ab_after", "inv_ba_before", "inv_ba_after", "displacement_ab",
                                 "displacement_ba")}
    attrs["zoomout_seconds"] = float(ref["seconds"])
    inputs = {"intake_a": intake_a_path, "intake_b": intake_b_path, "cut_a": cut_a_path, "cut_b": cut_b_path,
              "distill": distill_path, **({"surface_b": surface_b_path} if surface_b_path else {})}
    if refined:
        cut_a, art_a = read_cut_side(cut_a_path)
        cut_b, art_b = read_cut_side(cut_b_path)
        matches = vertex_matches(ref["vertex_ab"], ref["vertex_ba"], FA, FB, ref["accepted_ab"], ref["accepted_ba"])
        dparams = d.params
        surfaces = None
        if dparams.get("surface", "pl") == "neural":
            from .neural_surface import FrozenSurface
            from .stage_overfit import read_surface

            if surface_b_path is None:
                raise SurfaceInputError("distill-map used surface: neural: give refine-map the overfit-fB artifact (--surface-b)")
            surfaces = (None, FrozenSurface(read_surface(surface_b_path, "B")))
        dp = DistillParams(
            n_iterations=params["iterations"], lr=params["lr"], warmup=0, n_matches=params["n_matches"],
            n_domain=dparams["n_domain"], n_neighbours=dparams["n_neighbours"],
            neighbour_sigma=dparams["neighbour_sigma"], n_boundary=dparams["n_boundary"],
            w_matches=dparams["weight_matches"], w_fold=dparams["weight_fold"], w_cones=dparams["weight_cones"],
            w_seamless=dparams["weight_seamless"], w_smooth=params["weight_smooth"],
            outlier_every=params["outlier_every"], outlier_fraction=params["outlier_fraction"],
            checkpoint_every=dparams["checkpoint_every"],
        )
        octaves = params["fourier_octaves"]
        if octaves:  # a fresh h with Fourier input features: no warm start (another architecture)
            config, start = MapNetConfig(fourier_octaves=octaves), None
            dp = dataclasses.replace(dp, warmup=dparams["warmup"])
        else:
            config, start = MapNetConfig(**json.loads(d.attrs["h_config_json"])), d["h_weights"]
        checkpoint = Path(out_path).with_name(Path(out_path).name + ".checkpoint")
        result = distill(cut_a, cut_b, matches, dp, seed=params["seed"], checkpoint_path=checkpoint,
                         model_config=config, surfaces=surfaces, initial_weights=start)
        n_a = int(art_a["vertex_origin"].max()) + 1
        n_b = int(art_b["vertex_origin"].max()) + 1
        maps = extract_maps(result.model, cut_a, cut_b, n_a, n_b)
        arrays.update({k: maps[k] for k in ("map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary")})
        arrays.update({f"loss_{t}": np.asarray(result.losses[t], dtype=np.float64) for t in LOSS_TERMS})
        arrays["mapped_uv_a"] = np.asarray(maps["mapped_uv_a"], dtype=np.float64)
        arrays["h_weights"] = (torch.nn.utils.parameters_to_vector(result.model.parameters()).detach().numpy()
                               .astype(np.float32))
        stats = {k: int(maps[k]) for k in ("n_flipped", "n_overlap", "n_unlocated", "n_warped")}
        attrs.update(stats, iterations=int(result.iterations), train_seconds=float(result.seconds),
                     n_refined_matches=int(len(matches["src_face"])))
    else:
        for k in ("map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary", "mapped_uv_a", "h_weights"):
            arrays[k] = d[k]
        stats = {k: int(d.attrs[k]) for k in ("n_flipped", "n_overlap", "n_unlocated", "n_warped")}
        attrs.update(stats, iterations=0, train_seconds=0.0, n_refined_matches=0)
        checkpoint = None
    attrs["refined"] = refined
    attrs["h_config_json"] = json.dumps(result.model_config.__dict__) if refined else d.attrs["h_config_json"]
    write_artifact(out_path, "refine-map", arrays, params=params, seed=params["seed"], inputs=inputs, attrs=attrs,
                   code_fingerprint=code_fingerprint, clock=clock)
    if checkpoint is not None:
        checkpoint.unlink(missing_ok=True)
    log.info("refine-map: %s (A->B %s; B->A %s); flipped %d, overlap %d", "refined" if refined else "kept distill-map's maps",
             ref["reason_ab"], ref["reason_ba"], stats["n_flipped"], stats["n_overlap"])
    return attrs
