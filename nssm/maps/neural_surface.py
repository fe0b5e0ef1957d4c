"""Neural surfaces ``f: [-1,1]^2 -> R^3`` overfitted to a cut mesh's seamless parameterisation.

The paper's f_A / f_B (its "Seamless Neural Surface Map"): a residual MLP that maps the square onto
the surface, trained so that ``f(uv) = xyz`` on the SLIM layout, its normals (from the Jacobian)
agree with the face normals, and boundary twins land on the same 3D point (seamlessness).

Deviations from upstream (REFERENCE.md: 2 -> 256 x 8 blocks -> 3, Softplus, RMSprop 1e-4 for
200k iterations on a GPU), chosen to converge on 2 CPU cores, all configurable:

* optional Fourier features of the input (``fourier_octaves``; 0 = upstream's raw uv): a plain
  MLP needs ~10^5 iterations to resolve fingers and ears, with frequencies it needs ~10^3;
* Adam with a cosine schedule and early stop once the validation position error falls under
  ``early_stop_error`` (in units of sqrt(area));
* training points are drawn half by 3D area (each face by its surface area, uniform barycentric)
  and half uniformly in the square, so that neither small 3D detail nor stretched UV regions are
  starved; the target of each point is its exact piecewise-linear image.

Jacobians are central finite differences (step ``fd_step`` in uv); the nets are smooth (Softplus)
so the difference is accurate to ~step^2 and needs no double back-propagation.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from nssm.accel import to_cpu
from nssm.progress import tick as progress_tick
from nssm.checkpoint import load_checkpoint, save_checkpoint
from nssm.errors import NssmError
from nssm.geometry.triangles import barycentric_interpolate, face_areas, face_normals

log = logging.getLogger(__name__)

SQRT_AREA = 2.0  # cut-slim's xyz is scaled to area 4


class NeuralSurfaceError(NssmError):
    """Training a neural surface failed (NaN loss, bad checkpoint)."""


@dataclass(frozen=True)
class NeuralSurfaceConfig:
    """``grid_levels > 0`` adds a multi-resolution feature grid on the square (resolutions
    ``grid_base * 2^l`` up to ``grid_max``, ``grid_features`` channels each, bilinear lookup) whose
    features are fed to the MLP with uv: the Instant-NGP idea with dense 2D grids instead of hashing."""

    hidden: int = 256
    blocks: int = 8
    fourier_octaves: int = 0
    grid_levels: int = 0
    grid_base: int = 16
    grid_max: int = 256
    grid_features: int = 4


class NeuralSurface(nn.Module):
    """Residual MLP ``(N,2) uv -> (N,3) xyz``; Softplus activations (smooth, so normals exist)."""

    def __init__(self, config: NeuralSurfaceConfig = NeuralSurfaceConfig()):
        super().__init__()
        self.config = config
        n_in = 2 + 4 * config.fourier_octaves + config.grid_levels * config.grid_features
        self.register_buffer("frequencies", math.pi * 2.0 ** torch.arange(config.fourier_octaves, dtype=torch.float32))
        gen = torch.Generator().manual_seed(0)
        self.grids = nn.ParameterList(
            nn.Parameter(1e-4 * (2 * torch.rand(1, config.grid_features, r, r, generator=gen) - 1))
            for r in (min(config.grid_base * 2**level, config.grid_max) for level in range(config.grid_levels))
        )
        self.lin_in = nn.Linear(n_in, config.hidden)
        self.blocks = nn.ModuleList(
            nn.Sequential(nn.Linear(config.hidden, config.hidden), nn.Softplus(), nn.Linear(config.hidden, config.hidden))
            for _ in range(config.blocks)
        )
        self.act = nn.Softplus()
        self.lin_out = nn.Linear(config.hidden, 3)

    def encode(self, uv: torch.Tensor) -> torch.Tensor:
        parts = [uv]
        if self.config.fourier_octaves:
            ang = uv[..., None] * self.frequencies.to(uv.dtype)  # (N,2,F)
            parts += [torch.sin(ang).flatten(-2), torch.cos(ang).flatten(-2)]
        if len(self.grids):
            flat = uv.reshape(1, -1, 1, 2)
            for grid in self.grids:  # (1,C,N,1) -> (N,C)
                feat = torch.nn.functional.grid_sample(grid.to(uv.dtype), flat, mode="bilinear", align_corners=True)
                parts.append(feat[0, :, :, 0].T.reshape(*uv.shape[:-1], -1))
        return torch.cat(parts, dim=-1) if len(parts) > 1 else uv

    def forward(self, uv: torch.Tensor) -> torch.Tensor:
        y = self.act(self.lin_in(self.encode(uv)))
        for block in self.blocks:
            y = self.act(y + block(y))
        return self.lin_out(y)

    def jacobian(self, uv: torch.Tensor, step: float = 1e-3) -> torch.Tensor:
        """``(N,3,2)`` d xyz / d (u,v) by central differences (differentiable in the weights and in uv)."""
        e = torch.tensor([[step, 0.0], [0.0, step]], dtype=uv.dtype, device=uv.device)
        pts = torch.cat([uv + e[0], uv - e[0], uv + e[1], uv - e[1]])
        out = self(pts).reshape(4, len(uv), 3)
        return torch.stack([(out[0] - out[1]) / (2 * step), (out[2] - out[3]) / (2 * step)], dim=2)


class FrozenSurface:
    """A trained :class:`NeuralSurface` as the distillation's ``f_B``: ``q (N,2) -> (N,3)``, gradient
    in ``q`` only (weights frozen), points clamped into the square like :class:`nssm.geometry.surface.PLSurface`."""

    def __init__(self, model: NeuralSurface, fd_step: float = 1e-3):
        self.model = model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.fd_step = fd_step

    def to(self, device) -> "FrozenSurface":
        """Moves the weights (distill-map trains h beside them, on its device)."""
        self.model.to(device)
        return self

    def __call__(self, q: torch.Tensor) -> torch.Tensor:
        return self.model(q.clamp(-1.0, 1.0).to(torch.float32))

    def jacobian(self, q: torch.Tensor) -> torch.Tensor:
        return self.model.jacobian(q.clamp(-1.0, 1.0).to(torch.float32), self.fd_step)


# ----------------------------------------------------------------------------- training data


class SurfaceSamples:
    """Exact training points of a cut mesh: uv, xyz and the unit normal of the face they lie in."""

    def __init__(self, uv: np.ndarray, faces: np.ndarray, xyz: np.ndarray):
        from nssm.geometry.surface import PLSurface

        self.uv, self.faces, self.xyz = (np.asarray(uv, np.float64), np.asarray(faces, np.int64),
                                         np.asarray(xyz, np.float64))
        self.normals = face_normals(self.xyz, self.faces, unit=True, floor=1e-300)
        area = face_areas(self.xyz, self.faces)
        self.cdf = np.cumsum(area) / area.sum()
        self.pl = PLSurface(self.uv, self.faces, self.xyz)

    def draw(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(uv (n,2), xyz (n,3), normal (n,3))``: half by 3D area, half uniform in the square."""
        n_area = n // 2
        face = np.minimum(np.searchsorted(self.cdf, rng.random(n_area)), len(self.faces) - 1)
        r = rng.random((n_area, 2))
        flip = r.sum(1) > 1
        r[flip] = 1 - r[flip]
        bary = np.column_stack([1 - r.sum(1), r])
        uv_a = barycentric_interpolate(self.uv, self.faces, face, bary)
        xyz_a = barycentric_interpolate(self.xyz, self.faces, face, bary)
        uv_s = rng.random((n - n_area, 2)) * 2 - 1
        face_s, bary_s = self.pl.locate(uv_s)
        xyz_s = barycentric_interpolate(self.xyz, self.faces, face_s, bary_s)
        return (np.concatenate([uv_a, uv_s]), np.concatenate([xyz_a, xyz_s]),
                np.concatenate([self.normals[face], self.normals[face_s]]))


# ----------------------------------------------------------------------------- fitting


@dataclass(frozen=True)
class OverfitParams:
    iterations: int = 3000
    batch: int = 2048
    lr: float = 1e-3
    normal_weight: float = 1e-3
    seam_weight: float = 0.1
    n_seam: int = 256
    fd_step: float = 1e-3
    check_every: int = 250
    early_stop_error: float = 0.002
    checkpoint_every: int = 250


@dataclass
class OverfitResult:
    model: NeuralSurface
    config: NeuralSurfaceConfig
    params: OverfitParams
    seed: int
    iterations: int
    stopped_early: bool
    losses: dict  # "position", "normal", "seam", "total": (iterations,) float64; "check_error": (checks,)
    check_iterations: np.ndarray
    seconds: float


def _normals_from_jacobian(J: torch.Tensor) -> torch.Tensor:
    n = torch.cross(J[:, :, 0], J[:, :, 1], dim=1)
    return n / n.norm(dim=1, keepdim=True).clamp_min(1e-12)


def seam_pairs(n: int, generator: torch.Generator):
    """Boundary points on top/bottom and their glued twins on left/right (see nssm.maps.distill)."""
    from nssm.maps.distill import sample_boundary_twins

    p, q, _, _ = sample_boundary_twins(n, generator)
    return p, q


def validation_error(model: NeuralSurface, uv: torch.Tensor, xyz: torch.Tensor) -> float:
    """Mean distance of ``f(uv)`` to its exact piecewise-linear image, in units of sqrt(area)."""
    with torch.no_grad():
        return float((model(uv) - xyz).norm(dim=1).mean()) / SQRT_AREA


def overfit(
    samples: SurfaceSamples,
    config: NeuralSurfaceConfig = NeuralSurfaceConfig(),
    params: OverfitParams = OverfitParams(),
    seed: int = 0,
    checkpoint_path=None,
    progress: bool = True,
    stop_at: int | None = None,
    device=None,
) -> OverfitResult:
    """Fit a :class:`NeuralSurface` to ``samples``; resumable from ``checkpoint_path`` (same result
    as an uninterrupted run with the same seed). ``stop_at`` returns early, as if killed there.
    ``device``: where the loop runs (None: the CPU); batches are drawn on the CPU, the returned model is
    on the CPU (:mod:`nssm.accel`)."""
    t0 = time.perf_counter()
    device = torch.device("cpu" if device is None else device)
    torch.manual_seed(seed)
    model = NeuralSurface(config).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=params.lr)
    rng = np.random.default_rng(seed)
    gen = torch.Generator().manual_seed(seed + 1)
    v_uv, v_xyz, _ = samples.draw(8192, np.random.default_rng(seed + 2))
    v_uv = torch.as_tensor(v_uv, dtype=torch.float32, device=device)
    v_xyz = torch.as_tensor(v_xyz, dtype=torch.float32, device=device)
    curves = {k: [] for k in ("position", "normal", "seam", "total")}
    checks, check_its = [], []
    start, stopped = 0, False
    if checkpoint_path is not None and os.path.exists(checkpoint_path):
        ck = load_checkpoint(checkpoint_path, NeuralSurfaceError)  # weights only: a planted file runs no code
        if (ck.get("stage"), ck.get("seed"), ck.get("params"), ck.get("config"), ck.get("n_faces")) != (
            "overfit", seed, dataclasses.asdict(params), dataclasses.asdict(config), len(samples.faces)
        ):
            raise NeuralSurfaceError(f"{checkpoint_path}: checkpoint from a different run; delete it to start afresh")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        rng.bit_generator.state = ck["numpy_rng"]
        gen.set_state(ck["torch_rng"])
        curves = {k: v.tolist() for k, v in ck["losses"].items()}
        checks, check_its, start, stopped = list(ck["checks"]), list(ck["check_its"]), ck["iteration"], ck["stopped"]
        log.info("resuming %s at iteration %d", checkpoint_path, start)

    def state(it):  # tensors (on the CPU: it resumes on either device) and plain values only (read with weights_only)
        return {"stage": "overfit", "model": to_cpu(model.state_dict()), "optimizer": to_cpu(opt.state_dict()),
                "numpy_rng": rng.bit_generator.state, "torch_rng": gen.get_state(),
                "losses": {k: torch.tensor(v, dtype=torch.float64) for k, v in curves.items()},
                "checks": [float(c) for c in checks], "check_its": [int(i) for i in check_its], "iteration": int(it),
                "stopped": bool(stopped), "seed": int(seed),
                "params": dataclasses.asdict(params), "config": dataclasses.asdict(config),
                "n_faces": len(samples.faces)}

    end = params.iterations if stop_at is None else min(stop_at, params.iterations)
    bar = range(start, end) if not stopped else range(0)
    if progress:
        from tqdm import tqdm

        bar = tqdm(bar, initial=start, total=params.iterations, desc="overfit", mininterval=2.0)
    for it in bar:
        for g in opt.param_groups:
            g["lr"] = params.lr * 0.5 * (1 + math.cos(math.pi * it / params.iterations))
        uv, xyz, nrm = (torch.as_tensor(a, dtype=torch.float32, device=device) for a in samples.draw(params.batch, rng))
        pos = ((model(uv) - xyz) ** 2).sum(1).mean()
        k = params.batch // 4  # normals on a quarter of the batch: 4 extra forwards per point
        normal = ((_normals_from_jacobian(model.jacobian(uv[:k], params.fd_step)) - nrm[:k]) ** 2).sum(1).mean()
        sp, sq = seam_pairs(params.n_seam, gen)
        fs = model(torch.cat([sp, sq]).to(device))
        seam = ((fs[: len(sp)] - fs[len(sp):]) ** 2).sum(1).mean()
        total = pos + params.normal_weight * normal + params.seam_weight * seam
        if not torch.isfinite(total):
            bad = next(n for n, v in (("position", pos), ("normal", normal), ("seam", seam)) if not torch.isfinite(v))
            raise NeuralSurfaceError(f"overfit: the {bad} loss became non-finite at iteration {it}")
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        for name, value in (("position", pos), ("normal", normal), ("seam", seam), ("total", total)):
            curves[name].append(float(value.detach()))
        if params.check_every and (it + 1) % params.check_every == 0:
            checks.append(validation_error(model, v_uv, v_xyz))
            check_its.append(it + 1)
            if checks[-1] <= params.early_stop_error:
                stopped = True
                log.info("overfit: validation error %.5f <= %.5f at iteration %d: stopping", checks[-1],
                         params.early_stop_error, it + 1)
        if checkpoint_path is not None and (stopped or (params.checkpoint_every and (it + 1) % params.checkpoint_every == 0)):
            save_checkpoint(checkpoint_path, state(it + 1))
        progress_tick("overfit", params.iterations if stopped else it + 1, params.iterations)
        if stopped:
            break
    done = len(curves["total"])
    if checkpoint_path is not None:
        save_checkpoint(checkpoint_path, state(done))
    model.cpu()
    return OverfitResult(model=model, config=config, params=params, seed=seed, iterations=done, stopped_early=stopped,
                         losses={**{k: np.asarray(v, np.float64) for k, v in curves.items()},
                                 "check_error": np.asarray(checks, np.float64)},
                         check_iterations=np.asarray(check_its, np.int64), seconds=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- fidelity


def fidelity_report(model: NeuralSurface, samples: SurfaceSamples, seed: int = 0, n: int = 20000,
                    fd_step: float = 1e-3) -> dict:
    """How well ``f`` reproduces the surface, in units of sqrt(area) (degrees for normals).

    ``position_*``: |f(uv) - exact PL image| on ``n`` fresh samples and all cut vertices;
    ``surface_*``: distance of f(uv) to the mesh (libigl point-mesh distance); ``normal_*``: angle
    between f's normal and the face normal; ``seam_*``: |f(p) - f(twin p)| on boundary twins.
    """
    import igl

    rng = np.random.default_rng(seed + 7)
    uv, xyz, nrm = samples.draw(n, rng)
    uv = np.concatenate([uv, samples.uv])
    xyz = np.concatenate([xyz, samples.xyz])
    with torch.no_grad():
        uv_t = torch.as_tensor(uv, dtype=torch.float32)
        pred = model(uv_t).double().numpy()
        normals = _normals_from_jacobian(model.jacobian(uv_t[:n], fd_step)).double().numpy()
        sp, sq = seam_pairs(4096, torch.Generator().manual_seed(seed + 8))
        seam = (model(sp) - model(sq)).norm(dim=1).double().numpy() / SQRT_AREA
    pos = np.linalg.norm(pred - xyz, axis=1) / SQRT_AREA
    d2, _, _ = igl.point_mesh_squared_distance(pred, samples.xyz, samples.faces)
    surf = np.sqrt(d2) / SQRT_AREA
    ang = np.degrees(np.arccos(np.clip((normals * nrm).sum(1), -1.0, 1.0)))
    return {
        "position_mean": float(pos.mean()), "position_max": float(pos.max()),
        "surface_mean": float(surf.mean()), "surface_max": float(surf.max()),
        "normal_mean_deg": float(ang.mean()), "normal_median_deg": float(np.median(ang)),
        "seam_mean": float(seam.mean()), "seam_max": float(seam.max()),
        "n_samples": int(len(uv)),
    }


def load_surface(weights: np.ndarray, config: dict) -> NeuralSurface:
    """Rebuild a :class:`NeuralSurface` from an overfit artifact's flat weights and config."""
    model = NeuralSurface(NeuralSurfaceConfig(**config))
    expected = sum(p.numel() for p in model.parameters())
    if len(weights) != expected:
        raise NeuralSurfaceError(f"overfit artifact holds {len(weights)} weights, its config needs {expected}")
    torch.nn.utils.vector_to_parameters(torch.as_tensor(np.asarray(weights), dtype=torch.float32), model.parameters())
    return model


def read_surface(path, side: str):
    """The trained f of an overfit artifact as a :class:`nssm.maps.neural_surface.NeuralSurface`."""
    from nssm.artifact import read_artifact

    art = read_artifact(path, f"overfit-f{side}")
    return load_surface(art["weights"], json.loads(art.attrs["config_json"]))
