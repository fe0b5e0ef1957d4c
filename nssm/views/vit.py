"""A plain-torch DINOv2 vision transformer (no timm), its feature wrapper and its ONNX export.

The module and parameter names follow the official DINOv2 code (facebookresearch/dinov2,
``dinov2/models/vision_transformer.py``), so the torch hub checkpoints
(``dinov2_vits14_pretrain.pth``, ``dinov2_vits14_reg4_pretrain.pth``, ...) load with
``load_state_dict(strict=True)``:

    patch_embed.proj.{weight,bias}  cls_token  pos_embed  register_tokens  mask_token
    blocks.{i}.norm1.*  blocks.{i}.attn.qkv.*  blocks.{i}.attn.proj.*  blocks.{i}.ls1.gamma
    blocks.{i}.norm2.*  blocks.{i}.mlp.fc1.*  blocks.{i}.mlp.fc2.*  blocks.{i}.ls2.gamma   (giant:
    blocks.{i}.mlp.w12.*  blocks.{i}.mlp.w3.*)  norm.{weight,bias}

The position embedding (learned at 518 px, a 37x37 grid) is resampled bicubically to the input's
patch grid exactly as DINOv2 does it (``interpolate_pos_encoding``: scale factor ``(g + 0.1) / 37`` and
no antialiasing for the original models, output size and antialiasing for the ``_reg`` models, the raw
table at 518x518). The resampling is written as two small interpolation matrices built from the grid
size, which reproduces ``F.interpolate(mode="bicubic")`` (tested) and exports to ONNX with a dynamic
image size (the legacy exporter cannot export antialiased bicubic resizing).

:class:`Dinov2Features` is the module that is exported: image -> attention keys of chosen blocks and
the CLS attention of one block; ``scripts/export_dinov2_onnx.py`` exports it and :mod:`nssm.views.dinov2` runs
it with onnxruntime.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from nssm.views.dinov2 import IMAGENET_MEAN, IMAGENET_STD, ModelError

# --------------------------------------------------------------------------------------------
# Configurations


@dataclass(frozen=True)
class VitConfig:
    """Architecture of one DINOv2 backbone.

    ``img_size`` is the pretraining resolution; it fixes the position-embedding table
    (``(img_size // patch_size) ** 2 + 1`` rows). Any input whose sides are multiples of
    ``patch_size`` is accepted.
    """

    name: str
    dim: int
    depth: int
    heads: int
    mlp_ratio: float = 4.0
    ffn: str = "mlp"  # "mlp" (fc1, GELU, fc2) or "swiglu" (w12, SiLU gate, w3; the giant model)
    patch_size: int = 14
    img_size: int = 518
    num_registers: int = 0
    interpolate_antialias: bool = False
    interpolate_offset: float = 0.1
    layerscale_init: float = 1e-5
    eps: float = 1e-6

    def __post_init__(self):
        if self.dim % self.heads:
            raise ModelError(f"config {self.name}: dim {self.dim} is not divisible by heads {self.heads}")
        if self.ffn not in ("mlp", "swiglu"):
            raise ModelError(f"config {self.name}: ffn must be 'mlp' or 'swiglu', not {self.ffn!r}")
        if self.img_size % self.patch_size:
            raise ModelError(f"config {self.name}: img_size {self.img_size} is not a multiple of {self.patch_size}")

    @property
    def grid(self) -> int:
        """Side of the pretraining patch grid (37 for the official models)."""
        return self.img_size // self.patch_size

    @property
    def head_dim(self) -> int:
        return self.dim // self.heads

    @property
    def hidden(self) -> int:
        """Width of the feed-forward layer (SwiGLU: 2/3 of it, rounded up to a multiple of 8)."""
        hidden = int(self.dim * self.mlp_ratio)
        if self.ffn == "swiglu":
            hidden = (int(hidden * 2 / 3) + 7) // 8 * 8
        return hidden

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def custom(cls, dim: int, depth: int, heads: int, **kwargs) -> "VitConfig":
        """A non-official configuration of the same family (tests, demos): e.g. ``custom(48, 4, 3, img_size=56)``."""
        return cls(name=kwargs.pop("name", "custom"), dim=dim, depth=depth, heads=heads, **kwargs)


_BASE = {
    "vits14": dict(dim=384, depth=12, heads=6),
    "vitb14": dict(dim=768, depth=12, heads=12),
    "vitl14": dict(dim=1024, depth=24, heads=16),
    "vitg14": dict(dim=1536, depth=40, heads=24, ffn="swiglu"),
}
#: The official hub backbones; the ``_reg`` variants have 4 register tokens and resize the position
#: embedding by output size with antialiasing (``interpolate_offset=0``), as in ``dinov2/hub/backbones.py``.
CONFIGS: dict[str, VitConfig] = {}
for _arch, _kw in _BASE.items():
    CONFIGS[_arch] = VitConfig(name=_arch, **_kw)
    CONFIGS[f"{_arch}_reg"] = VitConfig(
        name=f"{_arch}_reg", num_registers=4, interpolate_antialias=True, interpolate_offset=0.0, **_kw
    )
ARCHS = tuple(_BASE)


def get_config(arch: str, registers: bool = False) -> VitConfig:
    """The official configuration ``arch`` (``vits14|vitb14|vitl14|vitg14``, or with ``_reg``)."""
    name = arch if arch.endswith("_reg") or not registers else f"{arch}_reg"
    if name not in CONFIGS:
        raise ModelError(f"unknown DINOv2 architecture {arch!r}; known: {', '.join(ARCHS)} (and their _reg variants)")
    return CONFIGS[name]


# --------------------------------------------------------------------------------------------
# Position-embedding resampling (the exact equivalent of F.interpolate bicubic, as matrices)


def _cubic_conv(x: torch.Tensor, a: float) -> torch.Tensor:
    """Keys' cubic convolution kernel of parameter ``a`` at ``x`` (any sign), zero for |x| >= 2."""
    x = x.abs()
    near = ((a + 2) * x - (a + 3)) * x * x + 1
    far = ((a * x - 5 * a) * x + 8 * a) * x - 4 * a
    return torch.where(x < 1, near, torch.where(x < 2, far, torch.zeros_like(x)))


def bicubic_matrix(n_out: torch.Tensor, n_in: int, offset: float, antialias: bool) -> torch.Tensor:
    """(n_out, n_in) float32 matrix ``W`` with ``W @ v`` = 1-D bicubic resampling of ``v`` to ``n_out``.

    ``n_out`` is a 0-d float32 tensor (so that it stays symbolic under export). The source-to-output
    scale is ``n_in / (n_out + offset)``, as ``F.interpolate`` uses with ``scale_factor=(n_out+offset)/n_in``
    (``offset=0``: with ``size=n_out``); ``align_corners=False``. Without antialiasing this is PyTorch's
    ``upsample_bicubic2d`` (a = -0.75, clamped border taps); with it, the PIL-style
    ``_upsample_bicubic2d_aa`` (a = -0.5, support widened by the scale when shrinking, normalised taps,
    identity when the size does not change). Agrees with ``F.interpolate`` to float32 rounding (~5e-6
    per weight; both are that far from a float64 evaluation).
    """
    i = torch.arange(n_out.to(torch.int64), dtype=torch.float32, device=n_out.device)
    j = torch.arange(n_in, dtype=torch.float32, device=n_out.device)
    scale = n_in / (n_out + offset)
    if not antialias:
        src = (i + 0.5) * scale - 0.5
        x0 = torch.clamp(torch.floor(src), max=n_in - 1)
        t = torch.clamp(src - x0, 0.0, 1.0)
        weights = torch.zeros(i.shape[0], n_in, dtype=torch.float32, device=n_out.device)
        for k, wk in enumerate((_cubic_conv(t + 1, -0.75), _cubic_conv(t, -0.75),
                                _cubic_conv(1 - t, -0.75), _cubic_conv(2 - t, -0.75))):
            idx = torch.clamp(x0 - 1 + k, 0, n_in - 1)
            weights = weights + wk[:, None] * (idx[:, None] == j[None, :]).to(torch.float32)
        return weights
    support = 2.0 * torch.clamp(scale, min=1.0)
    center = scale * (i + 0.5)
    invscale = torch.where(scale >= 1.0, 1.0 / scale, torch.ones_like(scale))
    xmin = torch.clamp(torch.trunc(center - support + 0.5), min=0.0)
    xmax = torch.clamp(torch.trunc(center + support + 0.5), max=float(n_in))
    inside = (j[None, :] >= xmin[:, None]) & (j[None, :] < xmax[:, None])
    w = _cubic_conv((j[None, :] - center[:, None] + 0.5) * invscale, -0.5) * inside.to(torch.float32)
    total = w.sum(dim=1, keepdim=True)
    w = w / torch.where(total == 0, torch.ones_like(total), total)
    # PyTorch's antialiased kernel leaves a dimension whose size does not change untouched.
    return torch.where(n_out == n_in, (i[:, None] == j[None, :]).to(torch.float32), w)


# --------------------------------------------------------------------------------------------
# Modules (names as in the official code)


class PatchEmbed(nn.Module):
    def __init__(self, cfg: VitConfig):
        super().__init__()
        self.proj = nn.Conv2d(3, cfg.dim, kernel_size=cfg.patch_size, stride=cfg.patch_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)  # (B, gh*gw, dim), row-major patches


class Attention(nn.Module):
    def __init__(self, cfg: VitConfig):
        super().__init__()
        self.heads = cfg.heads
        self.scale = cfg.head_dim**-0.5
        self.qkv = nn.Linear(cfg.dim, 3 * cfg.dim, bias=True)
        self.proj = nn.Linear(cfg.dim, cfg.dim, bias=True)

    def attend(self, x: torch.Tensor, need_weights: bool = False):
        """Returns (output (B,N,C), keys (B,N,C) = the k third of qkv(x), attention (B,h,N,N) or None)."""
        B, N, C = x.shape
        qkv = self.qkv(x)
        q, k, v = qkv.reshape(B, N, 3, self.heads, C // self.heads).permute(2, 0, 3, 1, 4).unbind(0)
        if need_weights:
            attn = ((q * self.scale) @ k.transpose(-2, -1)).softmax(dim=-1)
            out = attn @ v
        else:
            attn = None
            out = F.scaled_dot_product_attention(q, k, v)
        out = out.transpose(1, 2).reshape(B, N, C)
        return self.proj(out), qkv[:, :, C : 2 * C], attn

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.attend(x)[0]


class LayerScale(nn.Module):
    def __init__(self, dim: int, init: float):
        super().__init__()
        self.gamma = nn.Parameter(init * torch.ones(dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gamma


class Mlp(nn.Module):
    def __init__(self, cfg: VitConfig):
        super().__init__()
        self.fc1 = nn.Linear(cfg.dim, cfg.hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(cfg.hidden, cfg.dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class SwiGLUFFN(nn.Module):
    """The giant model's feed-forward layer (``SwiGLUFFNFused``): w3(silu(x1) * x2), (x1, x2) = w12(x)."""

    def __init__(self, cfg: VitConfig):
        super().__init__()
        self.w12 = nn.Linear(cfg.dim, 2 * cfg.hidden)
        self.w3 = nn.Linear(cfg.hidden, cfg.dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1, x2 = self.w12(x).chunk(2, dim=-1)
        return self.w3(F.silu(x1) * x2)


class Block(nn.Module):
    def __init__(self, cfg: VitConfig):
        super().__init__()
        self.norm1 = nn.LayerNorm(cfg.dim, eps=cfg.eps)
        self.attn = Attention(cfg)
        self.ls1 = LayerScale(cfg.dim, cfg.layerscale_init)
        self.norm2 = nn.LayerNorm(cfg.dim, eps=cfg.eps)
        self.mlp = SwiGLUFFN(cfg) if cfg.ffn == "swiglu" else Mlp(cfg)
        self.ls2 = LayerScale(cfg.dim, cfg.layerscale_init)

    def forward_with_keys(self, x: torch.Tensor, need_weights: bool = False):
        """Returns (block output, keys of this block's attention, attention probabilities or None)."""
        out, keys, attn = self.attn.attend(self.norm1(x), need_weights)
        x = x + self.ls1(out)
        x = x + self.ls2(self.mlp(self.norm2(x)))
        return x, keys, attn

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_with_keys(x)[0]


class DinoVisionTransformer(nn.Module):
    """The DINOv2 backbone; ``forward`` returns the normed CLS token like the hub models."""

    def __init__(self, cfg: VitConfig):
        super().__init__()
        self.config = cfg
        self.patch_size = cfg.patch_size
        self.num_registers = cfg.num_registers
        self.patch_embed = PatchEmbed(cfg)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, cfg.dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, cfg.grid * cfg.grid + 1, cfg.dim))
        if cfg.num_registers:
            self.register_tokens = nn.Parameter(torch.zeros(1, cfg.num_registers, cfg.dim))
        self.blocks = nn.ModuleList(Block(cfg) for _ in range(cfg.depth))
        self.norm = nn.LayerNorm(cfg.dim, eps=cfg.eps)
        self.mask_token = nn.Parameter(torch.zeros(1, cfg.dim))  # unused at inference; in the checkpoints

    def init_random(self, seed: int = 0) -> "DinoVisionTransformer":
        """Deterministic random weights (tests, demos, timings only): normals of std 0.02, unit norms,
        LayerScale 0.1 (instead of the 1e-5 training init, so that every block matters)."""
        gen = torch.Generator().manual_seed(seed)
        with torch.no_grad():
            for name, p in self.named_parameters():
                owner = name.split(".")[-2] if "." in name else ""
                if name.endswith("gamma"):
                    p.fill_(0.1)
                elif owner.startswith("norm"):
                    p.fill_(1.0 if name.endswith("weight") else 0.0)
                elif name == "mask_token":
                    p.zero_()
                else:
                    p.copy_(torch.randn(p.shape, generator=gen).clamp_(-2, 2) * 0.02)
        return self

    def interpolate_pos_encoding(self, gh: torch.Tensor, gw: torch.Tensor) -> torch.Tensor:
        """(1, 1 + gh*gw, dim) position embedding for a gh x gw patch grid (0-d float tensors)."""
        cfg = self.config
        M = cfg.grid
        pos = self.pos_embed.float()
        patch_pos = pos[0, 1:].reshape(M, M, cfg.dim)
        wh = bicubic_matrix(gh, M, cfg.interpolate_offset, cfg.interpolate_antialias)
        ww = bicubic_matrix(gw, M, cfg.interpolate_offset, cfg.interpolate_antialias)
        # DINOv2 returns the table unchanged when the grid is the pretraining grid (518 x 518 input).
        same = (gh == M) & (gw == M)
        j = torch.arange(M, dtype=torch.float32, device=pos.device)
        wh = torch.where(same, (torch.arange(wh.shape[0], device=pos.device)[:, None] == j[None, :]).float(), wh)
        ww = torch.where(same, (torch.arange(ww.shape[0], device=pos.device)[:, None] == j[None, :]).float(), ww)
        rows = (wh @ patch_pos.reshape(M, M * cfg.dim)).reshape(-1, M, cfg.dim)  # (gh, M, dim)
        grid = ww @ rows  # (gw, M) @ (gh, M, dim) -> (gh, gw, dim)
        return torch.cat((pos[:, :1], grid.reshape(1, -1, cfg.dim)), dim=1).to(self.pos_embed.dtype)

    def prepare_tokens(self, image: torch.Tensor) -> torch.Tensor:
        """(B,3,H,W) -> (B, 1 + registers + gh*gw, dim): [CLS, registers..., patches...]."""
        B, _, H, W = image.shape
        gh = torch.scalar_tensor(H // self.patch_size, dtype=torch.float32, device=image.device)
        gw = torch.scalar_tensor(W // self.patch_size, dtype=torch.float32, device=image.device)
        x = self.patch_embed(image)
        x = torch.cat((self.cls_token.expand(B, -1, -1), x), dim=1)
        x = x + self.interpolate_pos_encoding(gh, gw)
        if self.num_registers:
            x = torch.cat((x[:, :1], self.register_tokens.expand(B, -1, -1), x[:, 1:]), dim=1)
        return x

    def forward_features(self, image: torch.Tensor) -> dict:
        x = self.prepare_tokens(image)
        for blk in self.blocks:
            x = blk(x)
        x_norm = self.norm(x)
        r = 1 + self.num_registers
        return {
            "x_norm_clstoken": x_norm[:, 0],
            "x_norm_regtokens": x_norm[:, 1:r],
            "x_norm_patchtokens": x_norm[:, r:],
            "x_prenorm": x,
        }

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.forward_features(image)["x_norm_clstoken"]


# --------------------------------------------------------------------------------------------
# Checkpoints


def _official_state_dict(sd: dict) -> dict:
    """Unwrap training checkpoints ({'teacher'|'model'|'state_dict': ...}, 'backbone.'/'module.' prefixes,
    chunked blocks 'blocks.<chunk>.<i>.') to the hub key layout."""
    for key in ("teacher", "model", "state_dict"):
        if key in sd and isinstance(sd[key], dict):
            sd = sd[key]
    if any(k.startswith("backbone.") for k in sd):
        sd = {k[len("backbone."):]: v for k, v in sd.items() if k.startswith("backbone.")}
    sd = {k[len("module."):] if k.startswith("module.") else k: v for k, v in sd.items()}
    return {re.sub(r"^blocks\.\d+\.(\d+)\.", r"blocks.\1.", k): v for k, v in sd.items()}


def load_weights(model: DinoVisionTransformer, path) -> DinoVisionTransformer:
    """Load an official DINOv2 checkpoint (``dinov2_<arch>[_reg4]_pretrain.pth``) into ``model``, strictly."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: DINOv2 checkpoint not found -- download it as described in docs/dinov2.md")
    try:
        sd = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle/zip errors: not a torch checkpoint
        raise ModelError(f"{path}: cannot be read as a torch checkpoint ({exc})") from exc
    if not isinstance(sd, dict):
        raise ModelError(f"{path}: expected a state dict, found {type(sd).__name__}")
    sd = _official_state_dict(sd)
    own = model.state_dict()
    sd.setdefault("mask_token", own["mask_token"])  # unused at inference
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    wrong = [f"{k} {tuple(sd[k].shape)} vs {tuple(own[k].shape)}" for k in own if k in sd and sd[k].shape != own[k].shape]
    if missing or unexpected or wrong:
        cfg = model.config
        raise ModelError(
            f"{path}: not a checkpoint of {cfg.name} (dim {cfg.dim}, {cfg.depth} blocks, {cfg.num_registers} registers)"
            f"; missing {missing[:5]}{'...' if len(missing) > 5 else ''}"
            f", unexpected {unexpected[:5]}{'...' if len(unexpected) > 5 else ''}, shape mismatches {wrong[:3]}"
            " -- check --arch and --registers"
        )
    model.load_state_dict(sd, strict=True)
    return model


def build_model(cfg: VitConfig, weights=None, seed: int | None = None) -> DinoVisionTransformer:
    """The backbone of ``cfg`` in eval mode, with the checkpoint ``weights`` or random weights of ``seed``."""
    model = DinoVisionTransformer(cfg)
    if weights is not None:
        load_weights(model, weights)
    else:
        model.init_random(0 if seed is None else seed)
    return model.eval()


# --------------------------------------------------------------------------------------------
# The exported feature module


class Dinov2Features(nn.Module):
    """image (1,3,H,W) float32, ImageNet-normalised, H and W multiples of the patch size ->
    ``(keys_block{b} (1, gh*gw, dim) for b in blocks..., cls_attention (1, gh*gw))``.

    Keys: the k third of the fused qkv projection of block b's normed input, all heads concatenated,
    CLS and register tokens dropped. ``cls_attention``: the softmax attention of the CLS query to the
    patch tokens in block ``cls_block`` (default: the model's last block), averaged over heads (all, or
    ``cls_heads``)
    Blocks after the last one needed are not run.
    """

    def __init__(self, model: DinoVisionTransformer, blocks=(9, 11), cls_block: int | None = None, cls_heads=None):
        super().__init__()
        depth, heads = len(model.blocks), model.config.heads
        blocks = tuple(sorted({int(b) for b in blocks}))
        cls_block = depth - 1 if cls_block is None else int(cls_block)
        if not blocks or any(not 0 <= b < depth for b in (*blocks, cls_block)):
            raise ModelError(f"blocks {blocks} / cls block {cls_block} out of range for a {depth}-block model (0-based)")
        cls_heads = None if cls_heads is None else tuple(sorted({int(h) for h in cls_heads}))
        if cls_heads is not None and (not cls_heads or any(not 0 <= h < heads for h in cls_heads)):
            raise ModelError(f"cls heads {cls_heads} out of range for {heads} heads (0-based)")
        self.model = model
        self.blocks = blocks
        self.cls_block = cls_block
        self.cls_heads = cls_heads  # None: all heads; upstream NSSM averages heads (0, 2, 4, 5) of ViT-S
        self.output_names = tuple(f"keys_block{b}" for b in blocks) + ("cls_attention",)

    def forward(self, image: torch.Tensor):
        skip = 1 + self.model.num_registers
        x = self.model.prepare_tokens(image)
        keys, cls = [], None
        for i, blk in enumerate(self.model.blocks[: max(*self.blocks, self.cls_block) + 1]):
            x, k, attn = blk.forward_with_keys(x, need_weights=i == self.cls_block)
            if i in self.blocks:
                keys.append(k[:, skip:, :])
            if attn is not None:
                attn = attn if self.cls_heads is None else attn[:, list(self.cls_heads)]
                cls = attn[:, :, 0, skip:].mean(dim=1)
        return (*keys, cls)

    def metadata(self, **extra) -> dict[str, str]:
        """String metadata for the ONNX file (read back by :class:`nssm.views.dinov2.Dinov2Onnx`)."""
        from nssm import __version__

        cfg = self.model.config
        meta = {
            "nssm_model": "dinov2-features",
            "arch": cfg.name,
            "patch_size": str(cfg.patch_size),
            "blocks": json.dumps(list(self.blocks)),
            "cls_block": str(self.cls_block),
            "cls_heads": "all" if self.cls_heads is None else json.dumps(list(self.cls_heads)),
            "dim": str(cfg.dim),
            "depth": str(cfg.depth),
            "heads": str(cfg.heads),
            "registers": str(cfg.num_registers),
            "mean": json.dumps(list(IMAGENET_MEAN)),
            "std": json.dumps(list(IMAGENET_STD)),
            "config": json.dumps(cfg.to_dict(), sort_keys=True),
            "nssm_version": __version__,
        }
        meta.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in extra.items()})
        return meta


def count_parameters(model: nn.Module) -> int:
    return sum(t.numel() for t in model.parameters())


__all__ = [
    "ARCHS",
    "CONFIGS",
    "Dinov2Features",
    "DinoVisionTransformer",
    "VitConfig",
    "bicubic_matrix",
    "build_model",
    "count_parameters",
    "get_config",
    "load_weights",
]
