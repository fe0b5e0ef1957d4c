"""DINOv2 features on CPU through onnxruntime, and the paper's per-pair foreground rule.

The ONNX file is written once, on a machine with the weights, by ``scripts/export_dinov2_onnx.py``
(see docs/dinov2.md); nothing is downloaded at run time. The model takes one ImageNet-normalised image
(1,3,H,W) float32 with H, W multiples of the patch size (14) and returns ``keys_block{b}``
(1, gh*gw, dim) for the exported blocks and ``cls_attention`` (1, gh*gw).

Light on purpose: numpy at import, onnxruntime when a model is opened, never torch.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np

from nssm.errors import NssmError

log = logging.getLogger(__name__)

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
KEYS_OUTPUT = re.compile(r"^keys_block(\d+)$")
CLS_OUTPUT = "cls_attention"
EXPORT_COMMAND = (
    "python scripts/export_dinov2_onnx.py --arch vits14 --weights dinov2_vits14_pretrain.pth "
    "--blocks 9 11 --out {path}"
)


class ModelError(NssmError):
    """A DINOv2 model file or checkpoint is missing, unreadable or not what the pipeline needs."""


class ModelNotFoundError(ModelError):
    """The ONNX file does not exist (it is exported once, see docs/dinov2.md)."""


class ModelOutputsError(ModelError):
    """The ONNX file's inputs/outputs are not those of an exported DINOv2 feature model."""


class Dinov2Onnx:
    """An exported DINOv2 feature model opened with onnxruntime (``threads`` intra-op threads; on the GPU where
    ``device`` allows it and onnxruntime has CUDA, :func:`nssm.accel.onnx_providers`).

    Attributes: ``path``, ``threads``, ``blocks`` (tuple of int, sorted), ``patch_size``, ``dim``,
    ``mean``/``std`` (3-tuples), ``dim`` (int, or None without metadata), ``random_weights`` (bool),
    ``metadata`` (dict of str, as written by the export script). Without metadata the model is taken to
    use patch 14 and ImageNet mean/std.
    """

    def __init__(self, path, threads: int = 1, device: str = "auto"):
        self.path = Path(path)
        self.threads = int(threads)
        if not self.path.is_file():
            raise ModelNotFoundError(
                f"{self.path}: DINOv2 ONNX model not found -- export it once on a machine with the weights: "
                + EXPORT_COMMAND.format(path=self.path)
                + " (see docs/dinov2.md), or set vit_features.backend to 'embedded'"
            )
        import onnxruntime as ort

        from nssm.accel import onnx_providers

        providers = onnx_providers(device)
        options = ort.SessionOptions()
        options.intra_op_num_threads = max(1, self.threads)
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.log_severity_level = 3
        # No busy-waiting between ops: stages share few cores (measured: less CPU, same or better wall time).
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            self._session = ort.InferenceSession(str(self.path), options, providers=providers)
        except Exception as exc:  # onnxruntime raises its own exception types for corrupt/foreign files
            raise ModelError(
                f"{self.path}: onnxruntime cannot load this file ({exc}) -- re-export it with "
                + EXPORT_COMMAND.format(path=self.path)
            ) from exc
        if providers[0] != "CPUExecutionProvider":
            log.info("%s: onnxruntime providers %s", self.path, self._session.get_providers())
        self._input, self.blocks = self._check_io()
        self.metadata = dict(self._session.get_modelmeta().custom_metadata_map)
        self.patch_size = int(self.metadata.get("patch_size", 14))
        self.mean = tuple(json.loads(self.metadata["mean"])) if "mean" in self.metadata else IMAGENET_MEAN
        self.std = tuple(json.loads(self.metadata["std"])) if "std" in self.metadata else IMAGENET_STD
        self.dim = int(self.metadata["dim"]) if "dim" in self.metadata else None
        self.random_weights = self.metadata.get("random_weights") == "true"
        if self.random_weights:
            log.warning("%s was exported with random weights: its features are meaningless (tests/demos only)", self.path)
        if "blocks" in self.metadata and tuple(sorted(json.loads(self.metadata["blocks"]))) != self.blocks:
            raise ModelOutputsError(
                f"{self.path}: metadata says blocks {self.metadata['blocks']} but the outputs are for blocks "
                f"{list(self.blocks)} -- re-export the model"
            )

    def _check_io(self):
        inputs = self._session.get_inputs()
        outputs = {o.name: o for o in self._session.get_outputs()}
        keys = {int(m.group(1)): name for name in outputs if (m := KEYS_OUTPUT.match(name))}
        needed = "one input image (1,3,H,W) and outputs keys_block<b> (one or more, (1,n,dim)) and cls_attention (1,n)"
        has = (
            f"inputs {[(i.name, i.shape) for i in inputs]}, outputs {[(o.name, o.shape) for o in outputs.values()]}"
        )
        bad_rank = [name for name in keys.values() if len(outputs[name].shape) != 3]
        if CLS_OUTPUT in outputs and len(outputs[CLS_OUTPUT].shape) != 2:
            bad_rank.append(CLS_OUTPUT)
        if len(inputs) != 1 or len(inputs[0].shape) != 4 or not keys or CLS_OUTPUT not in outputs or bad_rank:
            raise ModelOutputsError(
                f"{self.path}: not a DINOv2 feature model: it has {has}; needed: {needed} -- export it with "
                + EXPORT_COMMAND.format(path=self.path)
            )
        self._outputs = [keys[b] for b in sorted(keys)] + [CLS_OUTPUT]
        return inputs[0].name, tuple(sorted(keys))

    def features(self, rgb: np.ndarray) -> dict:
        """Features of one image.

        rgb: (H,W,3) uint8, H and W multiples of ``patch_size``.
        Returns ``{"keys": {block: (gh,gw,dim) float32}, "saliency": (gh,gw) float32}``; saliency is the
        CLS attention to the patches (head mean), min-max normalised to [0,1] (all zeros if constant).
        Patch (r, c) covers pixels [r*p, (r+1)*p) x [c*p, (c+1)*p).
        """
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"expected an (H,W,3) uint8 image, got {rgb.shape} {rgb.dtype}")
        H, W, _ = rgb.shape
        p = self.patch_size
        if H % p or W % p or H == 0 or W == 0:
            raise ModelError(
                f"image of {H}x{W} px: both sides must be positive multiples of the patch size {p} "
                f"(render views at e.g. {p * 32} or {p * 64} px)"
            )
        gh, gw = H // p, W // p
        x = (rgb.astype(np.float32) / 255.0 - np.asarray(self.mean, np.float32)) / np.asarray(self.std, np.float32)
        x = np.ascontiguousarray(x.transpose(2, 0, 1)[None], dtype=np.float32)
        results = self._session.run(self._outputs, {self._input: x})
        keys = {}
        for block, value in zip(self.blocks, results[:-1]):
            value = np.asarray(value, np.float32)
            if value.shape[:2] != (1, gh * gw):
                raise ModelOutputsError(
                    f"{self.path}: keys_block{block} has shape {value.shape} for a {gh}x{gw} patch grid "
                    f"(patch size {p}): the model's patch size differs from its metadata -- re-export it"
                )
            keys[block] = value[0].reshape(gh, gw, value.shape[2])
        cls = np.asarray(results[-1], np.float64).reshape(-1)
        if cls.shape[0] != gh * gw:
            raise ModelOutputsError(f"{self.path}: cls_attention has {cls.shape[0]} values for {gh * gw} patches")
        span = cls.max() - cls.min()
        saliency = (cls - cls.min()) / span if span > 0 else np.zeros_like(cls)
        return {"keys": keys, "saliency": saliency.reshape(gh, gw).astype(np.float32)}


def pca_foreground(keys_a, keys_b, saliency_a, saliency_b, threshold: float = 0.05):
    """The paper's foreground rule for one image pair.

    keys_a (Na,d), keys_b (Nb,d): patch descriptors of both images (any float dtype);
    saliency_a (Na,), saliency_b (Nb,): normalised CLS attention in [0,1].
    PCA is fitted jointly on both images' keys (centred on their joint mean); each patch is projected
    on PC1. PC1's sign is chosen so that the salient patches (saliency > threshold, both images
    together) have a positive mean projection -- the upstream implementation's rule
    (``dino_wrapper/dino.py: extract_fg_mask``); if that mean is exactly 0 or no patch is salient, the
    sign under which the positive side agrees with the saliency mask on more patches; if still tied,
    the sign making PC1's largest component positive. Foreground = strictly positive side.
    Returns (fg_a (Na,) bool, fg_b (Nb,) bool). Deterministic and independent of the sign the
    eigensolver returns; negating every key gives the same answer whenever a patch is salient.
    """
    a = np.asarray(keys_a, np.float64)
    b = np.asarray(keys_b, np.float64)
    sa = np.asarray(saliency_a, np.float64).reshape(-1)
    sb = np.asarray(saliency_b, np.float64).reshape(-1)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"keys must be (Na,d) and (Nb,d) with the same d, got {a.shape} and {b.shape}")
    if sa.shape[0] != a.shape[0] or sb.shape[0] != b.shape[0]:
        raise ValueError(f"saliency lengths {sa.shape[0]}, {sb.shape[0]} do not match keys {a.shape[0]}, {b.shape[0]}")
    x = np.concatenate([a, b])
    if x.shape[0] == 0:
        return np.zeros(0, bool), np.zeros(0, bool)
    x = x - x.mean(axis=0)
    if x.shape[0] >= x.shape[1]:
        _, vectors = np.linalg.eigh(x.T @ x)
        pc1 = vectors[:, -1]
    else:
        pc1 = np.linalg.svd(x, full_matrices=False)[2][0]
    proj = x @ pc1
    salient = np.concatenate([sa, sb]) > threshold
    sign = float(np.sign(proj[salient].mean())) if salient.any() else 0.0
    if sign == 0.0:
        agree = np.count_nonzero((proj > 0) == salient) - np.count_nonzero((proj < 0) == salient)
        sign = float(np.sign(agree)) or float(np.sign(pc1[np.argmax(np.abs(pc1))])) or 1.0
    fg = sign * proj > 0
    return fg[: a.shape[0]], fg[a.shape[0] :]


__all__ = [
    "CLS_OUTPUT",
    "Dinov2Onnx",
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "ModelError",
    "ModelNotFoundError",
    "ModelOutputsError",
    "pca_foreground",
]
