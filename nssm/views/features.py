"""Per-patch descriptors of every rendered view, behind one interface (the vit-features stage).

Backends:

* ``embedded`` (needs no downloaded weights): intrinsic wave-kernel signatures (WKS, from the mesh
  Laplacian's eigenpairs) rasterised through the face-id buffer, plus view-frame cues that break the
  left/right symmetry the way the paper's coloured lights do: the surface normal in the camera frame
  and the position in the image relative to the silhouette. Foreground is exact: a patch is
  foreground when its centre pixel sees the mesh.
* ``dinov2``: the paper's descriptors, from an ONNX export of DINOv2 run by onnxruntime
  (:mod:`nssm.views.dinov2`): attention keys of ``match_block`` and ``align_block`` and the CLS-attention
  saliency; the foreground is decided per pair (joint PCA, :func:`nssm.views.dinov2.pca_foreground`).
* ``auto``: dinov2 when ``onnx_path`` exists, else embedded; the choice is logged and stored.

Every backend returns, for ``v`` views on a ``gh x gw`` patch grid: ``match (v,gh,gw,d)``,
``align (a,gh,gw,d')`` for the roll-0 view of each yaw, ``foreground (v,gh,gw) bool`` and
``saliency (v,gh,gw) float32``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from nssm.errors import NssmError
from nssm.geometry.triangles import face_normals

log = logging.getLogger(__name__)


class FeatureError(NssmError):
    """Features cannot be computed (missing model, empty views)."""


def resolve_backend(params: dict, root: Path | None = None) -> str:
    """``auto`` -> ``dinov2`` if the ONNX file exists, else ``embedded``."""
    backend = params["backend"]
    if backend != "auto":
        return backend
    onnx = Path(params["onnx_path"])
    if root is not None and not onnx.is_absolute():
        onnx = Path(root) / onnx
    chosen = "dinov2" if onnx.is_file() else "embedded"
    log.info("backend auto -> %s (%s %s)", chosen, onnx, "found" if chosen == "dinov2" else "not found")
    return chosen


def align_views(yaw_index: np.ndarray, roll_index: np.ndarray, n_yaw: int, n_roll: int) -> np.ndarray:
    """For each yaw, the grid view whose roll is closest to 0 degrees: ``(n_yaw,) int64`` view ids."""
    rolls = -90.0 + 180.0 * np.arange(n_roll) / n_roll
    j0 = int(np.argmin(np.abs(rolls)))
    views = []
    for i in range(n_yaw):
        hit = np.flatnonzero((yaw_index == i) & (roll_index == j0))
        if len(hit) != 1:
            raise FeatureError(f"no roll-0 view for yaw index {i}; the render grid is inconsistent")
        views.append(int(hit[0]))
    return np.array(views, dtype=np.int64)


def patch_grid(resolution: int, patch_size: int) -> tuple[int, int]:
    if resolution % patch_size:
        raise FeatureError(f"resolution {resolution} is not a multiple of the patch size {patch_size}")
    return resolution // patch_size, resolution // patch_size


def patch_centres(resolution: int, patch_size: int) -> np.ndarray:
    """Image positions ``(gh*gw, 2)`` of the patch centres, row-major (x, y)."""
    gh, gw = patch_grid(resolution, patch_size)
    rows, cols = np.meshgrid(np.arange(gh), np.arange(gw), indexing="ij")
    return np.stack([(cols.ravel() + 0.5) * patch_size, (rows.ravel() + 0.5) * patch_size], axis=1)


# ------------------------------------------------------------------------------------ embedded


def wave_kernel_signature(V, F, n_eigenpairs: int, n_energies: int) -> np.ndarray:
    """Per-vertex WKS ``(n, n_energies) float64``, each row of unit length.

    Eigenpairs of the robust (intrinsic Delaunay) Laplacian, WKS energies from pyFM's automatic
    log-spaced schedule; columns are scaled to unit area-weighted norm first so that every
    energy band weighs the same.
    """
    import robust_laplacian
    import scipy.sparse.linalg as sla
    from pyFM.signatures import auto_WKS

    L, M = robust_laplacian.mesh_laplacian(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64))
    k = min(n_eigenpairs, len(V) - 2)
    evals, evecs = sla.eigsh(L, k=k, M=M, sigma=-1e-8)
    order = np.argsort(evals)
    evals, evecs = np.clip(evals[order], 0.0, None), evecs[:, order]
    wks = auto_WKS(evals, evecs, n_energies, scaled=True)
    area = M.diagonal()
    wks = wks / np.sqrt((area[:, None] * wks**2).sum(0, keepdims=True))
    return wks / np.linalg.norm(wks, axis=1, keepdims=True)


def embedded_align_columns(params: dict) -> slice:
    """Columns of the embedded descriptor used for alignment: WKS + camera-frame normal.

    The silhouette-relative position is left out: it is the same for front and back views of a
    left/right symmetric shape. Measured on the first 20 co-aligned FAUST dev pairs (exact /
    off-by-one / wrong, bench/results/align.md): WKS only 13/3/4, WKS + normal 16/2/2, all columns 15/3/2.
    """
    return slice(0, int(params["embedded_n_descriptors"]) + 3)


def embedded_features(V, F, views: dict, params: dict, progress: bool = True) -> dict:
    """Embedded backend: WKS + camera-frame normal + silhouette-relative position per patch.

    ``views``: the render-views arrays (``face_id (v,h,w)``, ``rotation (v,3,3)``) and attrs
    (``resolution``, ``yfov_deg``, ``camera_distance``). Descriptor of a patch = mean over its
    centre and four sub-sample pixels that see the mesh of [WKS, w_n * normal, w_p * position],
    WKS renormalised to unit length.
    """
    from tqdm import tqdm

    from nssm.views.render import lift_pixels

    resolution = int(views["resolution"])
    ps = int(params["patch_size"])
    gh, gw = patch_grid(resolution, ps)
    wks = wave_kernel_signature(V, F, params["embedded_n_eigenpairs"], params["embedded_n_descriptors"])
    F = np.asarray(F, dtype=np.int64)
    unit_normals = face_normals(V, F, unit=True, floor=1e-300)
    centres = patch_centres(resolution, ps)
    offsets = np.array([[0.0, 0.0], [-0.25, -0.25], [0.25, -0.25], [-0.25, 0.25], [0.25, 0.25]]) * ps
    samples = (centres[:, None, :] + offsets[None]).reshape(-1, 2)  # (gh*gw*5, 2)
    n_views = len(views["face_id"])
    dim = wks.shape[1] + 5
    match = np.zeros((n_views, gh, gw, dim), dtype=np.float32)
    foreground = np.zeros((n_views, gh, gw), dtype=bool)
    w_n, w_p = params["embedded_normal_weight"], params["embedded_position_weight"]
    for v in tqdm(range(n_views), desc="embedded features", unit="view", disable=not progress):
        face, bary = lift_pixels(V, F, views["rotation"][v], views["face_id"][v], samples, resolution,
                                 views["yfov_deg"], views["camera_distance"])
        face = face.reshape(gh * gw, 5)
        hit = face >= 0
        fg = hit[:, 0]
        if not fg.any():
            continue
        # silhouette frame of this view: centroid and RMS radius of the covered pixels
        mask = views["face_id"][v] >= 0
        rows, cols = np.nonzero(mask)
        cx, cy = cols.mean() + 0.5, rows.mean() + 0.5
        radius = np.sqrt(((cols + 0.5 - cx) ** 2 + (rows + 0.5 - cy) ** 2).mean())
        safe = np.where(hit, face, 0)
        corner_w = wks[F[safe]]  # (P,5,3,E)
        weights = np.where(hit[..., None], np.nan_to_num(bary.reshape(gh * gw, 5, 3)), 0.0)
        point_wks = np.einsum("psk,pske->pse", weights, corner_w)
        normals = unit_normals[safe] @ np.asarray(views["rotation"][v]).T  # camera frame
        count = np.maximum(hit.sum(1, keepdims=True), 1)
        mean_wks = point_wks.sum(1) / count
        mean_wks /= np.maximum(np.linalg.norm(mean_wks, axis=1, keepdims=True), 1e-12)
        mean_normal = (normals * hit[..., None]).sum(1) / count
        position = np.stack([(centres[:, 0] - cx) / radius, (centres[:, 1] - cy) / radius], axis=1)
        desc = np.concatenate([mean_wks, w_n * mean_normal, w_p * position], axis=1)
        desc[~fg] = 0.0
        match[v] = desc.reshape(gh, gw, dim)
        foreground[v] = fg.reshape(gh, gw)
    if not foreground.any():
        raise FeatureError("no view has a single foreground patch; check the render-views artifact")
    return {"match": match, "foreground": foreground, "saliency": foreground.astype(np.float32),
            "vertex_descriptor": wks.astype(np.float32)}


def patch_vertex_field(V, F, views: dict, field: np.ndarray, patch_size: int) -> np.ndarray:
    """``(v, gh, gw, c) float32``: a per-vertex ``field (n, c)`` at every patch of every view, averaged over the
    patch centre and four sub-sample pixels that see the mesh (as the embedded descriptor is); 0 on background."""
    from nssm.views.render import lift_pixels

    resolution = int(views["resolution"])
    gh, gw = patch_grid(resolution, patch_size)
    F = np.asarray(F, dtype=np.int64)
    field = np.asarray(field, dtype=np.float32)
    centres = patch_centres(resolution, patch_size)
    offsets = np.array([[0.0, 0.0], [-0.25, -0.25], [0.25, -0.25], [-0.25, 0.25], [0.25, 0.25]]) * patch_size
    samples = (centres[:, None, :] + offsets[None]).reshape(-1, 2)
    out = np.zeros((len(views["face_id"]), gh * gw, field.shape[1]), dtype=np.float32)
    for v in range(len(views["face_id"])):
        face, bary = lift_pixels(V, F, views["rotation"][v], views["face_id"][v], samples, resolution,
                                 views["yfov_deg"], views["camera_distance"])
        face, bary = face.reshape(gh * gw, 5), np.nan_to_num(bary.reshape(gh * gw, 5, 3))
        hit = face >= 0
        weights = np.where(hit[..., None], bary, 0.0)
        values = np.einsum("psk,pskc->pc", weights, field[F[np.where(hit, face, 0)]])
        out[v] = values / np.maximum(hit.sum(1, keepdims=True), 1)
    return out.reshape(len(views["face_id"]), gh, gw, field.shape[1])


# ------------------------------------------------------------------------------------ dinov2


def dinov2_features(views: dict, params: dict, onnx_path: Path, threads: int, progress: bool = True,
                    device: str = "auto") -> dict:
    """DINOv2 backend: keys of the match and align blocks and the CLS saliency of every view."""
    from tqdm import tqdm

    from nssm.views.dinov2 import Dinov2Onnx

    model = Dinov2Onnx(onnx_path, threads=threads, device=device)
    rgb = views["rgb"]
    match, align_keys, saliency = [], [], []
    for v in tqdm(range(len(rgb)), desc="dinov2 features", unit="view", disable=not progress):
        out = model.features(rgb[v])
        for block in (params["match_block"], params["align_block"]):
            if block not in out["keys"]:
                raise FeatureError(
                    f"{onnx_path}: the model exports keys of blocks {sorted(out['keys'])} but block {block} is "
                    f"configured; re-export with --blocks {params['match_block']} {params['align_block']}"
                )
        match.append(out["keys"][params["match_block"]].astype(np.float16))
        align_keys.append(out["keys"][params["align_block"]].astype(np.float16))
        saliency.append(out["saliency"].astype(np.float32))
    saliency = np.stack(saliency)
    return {
        "match": np.stack(match),
        "align_all": np.stack(align_keys),
        "saliency": saliency,
        "foreground": saliency > params["saliency_threshold"],
    }


