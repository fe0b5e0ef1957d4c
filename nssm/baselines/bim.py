"""The BIM baseline (Blended Intrinsic Maps, Kim et al. 2011) from the results stored with a dataset.

Nothing is recomputed, so BIM applies only to the datasets that ship its results:

* TOSCA non-isometric: ``vtx_5k/maps/BIM.zip`` holds BIM's dense vertex maps (both directions of
  every test pair); :func:`run_bim` turns a pair's two maps into a ``baseline-bim`` map artifact,
  scored by the evaluate stage like every other method.
* SHREC'07: ``bim/BenchResult_BlendedMap_<src>_to_<tgt>.txt`` holds only BIM's per-landmark errors;
  the report and the bench table read them (:func:`stored_bim_errors`).

Which datasets have which is said by their adapters (``bim_maps``, ``bim_results`` in
:mod:`nssm.data.datasets`), so the DAG asks for ``baseline-bim`` only where the maps exist.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from nssm.data.datasets import adapter
from nssm.errors import DatasetError

log = logging.getLogger(__name__)

# Baselines read from results stored with a dataset rather than computed.
STORED_BASELINES = ("bim",)


def bim_maps_path(adapter_name: str, root) -> Path:
    stored = adapter(adapter_name).bim_maps
    if stored is None:
        raise DatasetError(f"dataset adapter '{adapter_name}' has no stored BIM maps")
    return Path(root) / stored


def bim_result_path(adapter_name: str, root, src: str, tgt: str) -> Path:
    stored = adapter(adapter_name).bim_results
    if stored is None:
        raise DatasetError(f"dataset adapter '{adapter_name}' has no stored BIM results")
    return Path(root) / stored.format(src=src, tgt=tgt)


def dataset_baselines(adapter_name: str, baselines) -> list[str]:
    """The configured baselines the DAG computes (map + evaluate jobs) for a dataset of this adapter.

    ``bim`` needs the dataset's stored BIM dense maps, so only adapters with ``bim_maps`` get it.
    """
    has_maps = adapter(adapter_name).bim_maps is not None
    return [m for m in baselines if m not in STORED_BASELINES or (m == "bim" and has_maps)]


def stored_result_baselines(adapter_name: str, baselines) -> list[str]:
    """Configured baselines the report reads as stored per-pair errors (SHREC'07's BIM results)."""
    a = adapter(adapter_name)
    return [m for m in baselines if m == "bim" and a.bim_results is not None and a.bim_maps is None]


def _to_intake_vertex_map(label: str, input_map: np.ndarray, intake_src, intake_tgt) -> np.ndarray:
    """A vertex map in the input files' numbering -> the same map in intake numbering (src rows)."""
    input_index = np.asarray(intake_src["input_vertex_index"])
    to_tgt = np.asarray(intake_tgt["vertex_from_input"])
    if len(input_map) != len(intake_src["vertex_from_input"]):
        raise DatasetError(f"{label}: {len(input_map)} rows, but the source mesh file has "
                           f"{len(intake_src['vertex_from_input'])} vertices -- the map belongs to another mesh")
    if input_map.max() >= len(to_tgt):
        raise DatasetError(f"{label}: vertex id {input_map.max()} is out of range for the target mesh file "
                           f"({len(to_tgt)} vertices) -- the map belongs to another mesh")
    rows = np.full(len(input_index), -1, dtype=np.int64)
    has_input = input_index >= 0
    rows[has_input] = to_tgt[input_map[input_index[has_input]]]
    if (rows < 0).any():
        # Vertices intake added (hole filling) or target vertices it removed: take the nearest mapped vertex.
        from scipy.spatial import cKDTree

        ok = rows >= 0
        if not ok.any():
            raise DatasetError(f"{label}: no map row survives intake")
        V = np.asarray(intake_src["vertices"])
        nearest = cKDTree(V[ok]).query(V[~ok], k=1)[1]
        rows[~ok] = rows[ok][nearest]
        log.warning("%s: %d rows had no counterpart after intake; took the nearest mapped vertex's image",
                    label, int((~ok).sum()))
    return rows


def bim_maps(archive, src: str, tgt: str, intake_a, intake_b) -> dict:
    """BIM's stored maps of a TOSCA pair, both directions, as the dense-map arrays (intake numbering).

    ``intake_a``/``intake_b``: read intake artifacts. Missing archive or member -> DatasetError naming it.
    """
    from nssm.data.groundtruth import read_tosca_bim_map
    from nssm.evaluation.metrics import vertex_map_to_dense

    out = {}
    for key, (s, t, ia, ib) in {"ab": (src, tgt, intake_a, intake_b), "ba": (tgt, src, intake_b, intake_a)}.items():
        raw = read_tosca_bim_map(archive, s, t, n_vertices_src=len(ia["vertex_from_input"]),
                                 n_vertices_tgt=len(ib["vertex_from_input"]))
        vmap = _to_intake_vertex_map(f"{archive}!BIM/{s}_{t}.map", raw, ia, ib)
        face, bary = vertex_map_to_dense(vmap, len(ib["vertices"]), ib["faces"])
        out[f"map_{key}_face"], out[f"map_{key}_bary"] = face, bary
    return out


def stored_bim_errors(path, n_landmarks: int | None = None) -> dict:
    """BIM's reported result of a SHREC'07 pair in the report's terms (Acc; no map, so no Bij/Inv).

    ``acc`` is ``Stats.Average`` (direct error per landmark); ``acc_flip`` is ``StatsWithFlip.Average``,
    the better of the direct and the whole-map symmetry-flipped ground truth (not our per-row minimum).
    """
    from nssm.data.groundtruth import bim_benchmark_errors

    stored = bim_benchmark_errors(path, n_landmarks=n_landmarks)
    return {"acc": stored["average"], "acc_flip": stored["average_flip"], "errors": stored["errors"],
            "errors_flip": stored["errors_flip"], "flipped": stored["flipped"]}
