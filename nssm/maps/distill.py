"""Distil fuzzy matches into a seamless map ``h: [-1,1]^2 -> [-1,1]^2``.

The inter-surface map is ``f_B o h o P_A``: ``P_A`` is A's parameterisation (the SLIM ``uv``),
``h`` a residual MLP (:class:`MapNet`), ``f_B`` either the piecewise-linear inverse of B's
parameterisation (:class:`nssm.geometry.surface.PLSurface`, ``surface: pl``) or B's neural surface
(:class:`nssm.maps.neural_surface.FrozenSurface`, ``surface: neural``; the smoothness term then acts on
the Jacobian of ``f_B o h o f_A^-1``, see :func:`surface_map_jacobian`).

Orbifold of the square (``nssm.param.cut``): cone0 at a=(-1,1), cone1 at c=(1,-1), the centre cone
at b=(1,1) and b'=(-1,-1). Top (x,1) is glued to left (-1,-x) by the rotation by -90 deg
about a, bottom (x,-1) to right (1,-x) by -90 deg about c. :func:`seamless_warp` brings a point
that ``h`` sent outside back in, by the rotation of the region it lies in::

      corner a: x<-1, y>1  -> 180 deg about a     top    : y>1  -> -90 deg about a
      corner b: x>1,  y>1  -> 180 deg about b     left   : x<-1 -> +90 deg about a
      corner c: x>1,  y<-1 -> 180 deg about c     bottom : y<-1 -> -90 deg about c
      corner b': x<-1, y<-1 -> 180 deg about b'   right  : x>1  -> +90 deg about c

(the corner rows are tested first; an edge row applies when the other coordinate is in
[-1,1]). Each rotation is an element of the orbifold's group, so the warped point is the
same surface point; the b and b' corners (cone angle pi) turn by 180 deg about themselves.
A point far outside may need several rounds; after ``max_rounds`` the rest is clamped.

Losses (weights as in the paper): 1e4 L1 matches, 1e6 fold, 1e6 cones, 1e6 seamless,
0.1 smoothness; see :class:`DistillParams`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from nssm.accel import to_cpu
from nssm.checkpoint import save_checkpoint
from nssm.progress import tick as progress_tick
from nssm.errors import NssmError
from nssm.geometry.surface import PLSurface, TriangleLocator
from nssm.geometry.triangles import barycentric_interpolate, clip_barycentrics, signed_areas

log = logging.getLogger(__name__)

CORNERS = ((-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0))  # a, b, c, b'
A, B, C, B2 = (np.array(c) for c in CORNERS)
# region id -> (name, pivot, angle); 0 is "inside" (identity)
REGIONS = (
    ("inside", (0.0, 0.0), 0.0),
    ("corner_a", CORNERS[0], math.pi),
    ("corner_b", CORNERS[1], math.pi),
    ("corner_c", CORNERS[2], math.pi),
    ("corner_b2", CORNERS[3], math.pi),
    ("top", CORNERS[0], -math.pi / 2),
    ("left", CORNERS[0], math.pi / 2),
    ("bottom", CORNERS[2], -math.pi / 2),
    ("right", CORNERS[2], math.pi / 2),
)
TERMS = ("matches", "fold", "cones", "seamless", "smooth")


class DistillError(NssmError):
    """The distillation cannot run on these inputs."""


class DistillNaNError(DistillError):
    """A loss term became non-finite; ``iteration`` and ``term`` name where."""

    def __init__(self, iteration: int, term: str, value: float):
        self.iteration, self.term, self.value = iteration, term, value
        super().__init__(f"loss term '{term}' is {value} at iteration {iteration}")


# ----------------------------------------------------------------------------- inputs


@dataclass(frozen=True)
class CutSide:
    """One shape, cut and laid out on the square (arrays, cut-vertex numbering).

    uv ``(n_cut,2) float64``; faces ``(m,3) int64`` (face i = closed face i); xyz
    ``(n_cut,3) float64`` scaled to area 4; vertex_origin ``(n_cut,) int64``; twins ``(t,2)
    int64`` with twin_pivot ``(t,2)``, twin_angle ``(t,)``.
    """

    uv: np.ndarray
    faces: np.ndarray
    xyz: np.ndarray
    vertex_origin: np.ndarray
    twins: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    twin_pivot: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    twin_angle: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def from_cut(cls, cut, param) -> "CutSide":
        """From a :class:`nssm.param.cut.SquareCut` and its :class:`nssm.param.slim.Parameterisation`."""
        return cls(param.uv, cut.F, cut.V * param.scale, cut.vertex_origin, cut.twins, cut.twin_pivot, cut.twin_angle)


@dataclass(frozen=True)
class Matches:
    """Fuzzy matches: ``src_face (k,) int64``, ``src_bary (k,3)`` on A; ``tgt_face``, ``tgt_bary`` on B."""

    src_face: np.ndarray
    src_bary: np.ndarray
    tgt_face: np.ndarray
    tgt_bary: np.ndarray


def _field(obj, name):
    return obj[name] if isinstance(obj, dict) else getattr(obj, name)


def match_points(cut_a: CutSide, cut_b: CutSide, matches) -> tuple[np.ndarray, np.ndarray]:
    """``(p2d (k,2), q3d (k,3)) float64``: A points in A's UV, B points on B's scaled surface."""
    sf, sb = np.asarray(_field(matches, "src_face"), np.int64), np.asarray(_field(matches, "src_bary"), np.float64)
    tf, tb = np.asarray(_field(matches, "tgt_face"), np.int64), np.asarray(_field(matches, "tgt_bary"), np.float64)
    for name, f, cut in (("src_face", sf, cut_a), ("tgt_face", tf, cut_b)):
        if len(f) and (f.min() < 0 or f.max() >= len(cut.faces)):
            raise DistillError(f"{name} out of range for {len(cut.faces)} faces")
    if len(sf) == 0 or len(sf) != len(tf):
        raise DistillError(f"need the same non-zero number of source and target matches (got {len(sf)}, {len(tf)})")
    p2d = barycentric_interpolate(cut_a.uv, cut_a.faces, sf, sb)
    q3d = barycentric_interpolate(cut_b.xyz, cut_b.faces, tf, tb)
    return p2d, q3d


# ----------------------------------------------------------------------------- warp


def _rotate(x, pivot, cos, sin):
    d = x - pivot
    return pivot + torch.stack([cos * d[:, 0] - sin * d[:, 1], sin * d[:, 0] + cos * d[:, 1]], dim=1)


def warp_region(x: torch.Tensor) -> torch.Tensor:
    """Region id ``(N,) int64`` of each point (index into :data:`REGIONS`, 0 = inside)."""
    u, v = x[:, 0], x[:, 1]
    r = torch.zeros(len(x), dtype=torch.long, device=x.device)
    for rid, m in reversed(
        list(
            enumerate(
                [
                    (u < -1) & (v > 1),
                    (u > 1) & (v > 1),
                    (u > 1) & (v < -1),
                    (u < -1) & (v < -1),
                    v > 1,
                    u < -1,
                    v < -1,
                    u > 1,
                ],
                start=1,
            )
        )
    ):
        r = torch.where(m, torch.full_like(r, rid), r)  # reversed: corners override edges
    return r


def _tables(dtype, device, inverse=False):
    piv = torch.tensor([p for _, p, _ in REGIONS], dtype=dtype, device=device)
    ang = torch.tensor([(-a if inverse else a) for _, _, a in REGIONS], dtype=torch.float64)
    return piv, torch.cos(ang).to(dtype).to(device), torch.sin(ang).to(dtype).to(device)


def seamless_warp(x: torch.Tensor, max_rounds: int = 4) -> torch.Tensor:
    """Bring points ``x (N,2)`` that left the square back in (see the module docstring).

    Differentiable (each rotation is affine; the region choice carries no gradient).
    Points still outside after ``max_rounds`` rounds are clamped into the square.
    """
    piv, cos, sin = _tables(x.dtype, x.device)
    for _ in range(max_rounds):
        r = warp_region(x.detach())
        if not bool((r > 0).any()):
            return x
        x = _rotate(x, piv[r], cos[r], sin[r])
    return x.clamp(-1.0, 1.0)


def orbifold_images(q: np.ndarray) -> np.ndarray:
    """``(9,N,2)``: ``q`` and its images under the inverses of the 8 warp rotations (the
    copies of the square's points in the ring of regions around it)."""
    qt = torch.as_tensor(np.asarray(q, np.float64))
    piv, cos, sin = _tables(qt.dtype, qt.device, inverse=True)
    out = [_rotate(qt, piv[r].expand(len(qt), 2), cos[r], sin[r]) for r in range(len(REGIONS))]
    return torch.stack(out).numpy()


# ----------------------------------------------------------------------------- model


@dataclass(frozen=True)
class MapNetConfig:
    """Residual MLP ``2 -> width -> n_blocks x (two width linears) -> 2`` plus identity skip.

    ``fourier_octaves`` > 0 feeds ``[p, sin(2^k pi p), cos(2^k pi p)]`` for k < octaves to the first
    layer instead of ``p`` alone: a plain MLP is biased towards smooth functions and could not follow
    accurate matches into the small, strongly compressed regions of a layout (refine-map)."""

    width: int = 128
    n_blocks: int = 4
    activation: str = "softplus"
    fourier_octaves: int = 0


_ACTIVATION_GRAD = {
    "softplus": torch.sigmoid,
    "relu": lambda z: (z > 0).to(z.dtype),
    "silu": lambda z: torch.sigmoid(z) * (1 + z * (1 - torch.sigmoid(z))),
}


class MapNet(nn.Module):
    """``h(p) = p + g(p)``; the last layer of ``g`` is zero-initialised, so ``h`` starts as the identity."""

    def __init__(self, config: MapNetConfig = MapNetConfig()):
        super().__init__()
        self.config = config
        w = config.width
        act = {"softplus": nn.Softplus, "relu": nn.ReLU, "silu": nn.SiLU}[config.activation]
        self.inp = nn.Linear(2 + 4 * config.fourier_octaves, w)
        self.register_buffer("freqs", math.pi * 2.0 ** torch.arange(config.fourier_octaves, dtype=torch.float32),
                             persistent=False)
        self.blocks = nn.ModuleList(
            nn.Sequential(nn.Linear(w, w), act(), nn.Linear(w, w)) for _ in range(config.n_blocks)
        )
        self.act = act()
        self.out = nn.Linear(w, 2)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def encode(self, p: torch.Tensor) -> torch.Tensor:
        if not self.config.fourier_octaves:
            return p
        fp = (p[..., :, None] * self.freqs.to(p.dtype)).flatten(-2)  # (N, 2K): u octaves, then v octaves
        return torch.cat([p, torch.sin(fp), torch.cos(fp)], dim=-1)

    def _encoding_tangents(self, p: torch.Tensor) -> torch.Tensor:
        """``(2, N, 2 + 4K)``: d encode(p) / du and / dv."""
        n, k = len(p), self.config.fourier_octaves
        eye = torch.eye(2, dtype=p.dtype, device=p.device)
        d_p = eye[:, None, :].expand(2, n, 2)
        if not k:
            return d_p
        f = self.freqs.to(p.dtype)
        fp = p[:, :, None] * f  # (N, 2, K)
        out = []
        for j in range(2):
            mask = eye[j][None, :, None]  # only coordinate j's octaves depend on p_j
            d_sin = (f * torch.cos(fp) * mask).flatten(1)
            d_cos = (-f * torch.sin(fp) * mask).flatten(1)
            out.append(torch.cat([d_p[j], d_sin, d_cos], dim=1))
        return torch.stack(out)

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        y = self.act(self.inp(self.encode(p)))
        for blk in self.blocks:
            y = self.act(y + blk(y))
        return p + self.out(y)

    def forward_with_jacobian(self, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(h(p) (N,2), J (N,2,2))`` by explicit forward-mode propagation of the two
        input tangents (exact; one batched pass, cheaper than torch.func's vmap)."""
        dact = _ACTIVATION_GRAD[self.config.activation]

        def lin(layer, y, t):  # t: (2,N,W) tangents d/du, d/dv
            return layer(y), t @ layer.weight.T

        z = self.inp(self.encode(p))
        t = self._encoding_tangents(p) @ self.inp.weight.T
        y, t = self.act(z), dact(z) * t
        for blk in self.blocks:
            l1, a, l2 = blk
            z1, t1 = lin(l1, y, t)
            z2, t2 = lin(l2, a(z1), dact(z1) * t1)
            z = y + z2
            y, t = self.act(z), dact(z) * (t + t2)
        o, to = lin(self.out, y, t)  # to: (2,N,2), to[k,n,i] = d h_i / d x_k
        return p + o, torch.eye(2, dtype=p.dtype, device=p.device) + to.permute(1, 2, 0)


def map_jacobian(model: nn.Module, x: torch.Tensor, method: str = "analytic", eps: float = 1e-3) -> torch.Tensor:
    """Jacobians ``(N,2,2)`` of ``model`` at ``x (N,2)``, differentiable w.r.t. the weights.

    ``analytic``: :meth:`MapNet.forward_with_jacobian` (exact, fastest); ``jacrev``/``jacfwd``:
    exact (torch.func + vmap); ``fd``: central differences with step ``eps``.
    """
    if method == "analytic":
        return model.forward_with_jacobian(x)[1]
    if method in ("jacrev", "jacfwd"):
        jac = torch.func.jacrev if method == "jacrev" else torch.func.jacfwd
        return torch.func.vmap(jac(model))(x)
    if method == "fd":
        e = torch.eye(2, dtype=x.dtype, device=x.device) * eps
        cols = [(model(x + e[i]) - model(x - e[i])) / (2 * eps) for i in range(2)]
        return torch.stack(cols, dim=2)
    raise ValueError(f"unknown Jacobian method {method!r} (jacrev, jacfwd, fd)")


# ----------------------------------------------------------------------------- losses


def match_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean L1 distance ``(N,3)`` vs ``(N,3)`` (sum over coordinates)."""
    return (pred - target).abs().sum(dim=1).mean()


def fold_loss(det: torch.Tensor, min_det: float = -30.0) -> torch.Tensor:
    """Mean of ``max(-sign(det) exp(-det), 0)``: ``exp(-det)`` where the map folds, 0 elsewhere.
    ``det`` is clamped at ``min_det`` so a badly folded start cannot overflow."""
    det = det.clamp(min=min_det)
    return torch.relu(-torch.sign(det) * torch.exp(-det)).mean()


def cone_loss(h_corners: torch.Tensor, corners: torch.Tensor) -> torch.Tensor:
    """Mean squared distance of the mapped corners to the corners, ``(4,2)`` each."""
    return ((h_corners - corners) ** 2).sum(dim=1).mean()


def seam_loss(h_twin: torch.Tensor, h_point: torch.Tensor, pivot: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Mean squared ``|h(q) - R(angle)(h(p) - pivot) - pivot|^2`` for twins ``q = R p``."""
    rot = _rotate(h_point, pivot, torch.cos(angle), torch.sin(angle))
    return ((h_twin - rot) ** 2).sum(dim=1).mean()


def smooth_loss(J: torch.Tensor, J_neighbour: torch.Tensor) -> torch.Tensor:
    """Mean squared Frobenius norm of ``J - J_neighbour``, ``(N,2,2)`` each."""
    return ((J - J_neighbour) ** 2).sum(dim=(1, 2)).mean()


def sample_boundary_twins(n: int, generator: torch.Generator, dtype=torch.float32):
    """``(p (n,2), q (n,2), pivot (n,2), angle (n,))``: ``p`` uniform on top (first half,
    pivot a) and bottom (pivot c), ``q = R(-90 deg about pivot) p`` its twin on left / right."""
    t = torch.rand(n, generator=generator, dtype=dtype) * 2 - 1
    top = torch.arange(n) < (n + 1) // 2
    y = torch.where(top, torch.ones_like(t), -torch.ones_like(t))
    p = torch.stack([t, y], dim=1)
    pivot = torch.where(top[:, None], torch.tensor(A, dtype=dtype), torch.tensor(C, dtype=dtype))
    angle = torch.full((n,), -math.pi / 2, dtype=dtype)
    q = _rotate(p, pivot, torch.cos(angle), torch.sin(angle))
    return p, q, pivot, angle


# ----------------------------------------------------------------------------- training


@dataclass(frozen=True)
class DistillParams:
    """Optimisation settings; defaults follow the paper / upstream (see REFERENCE.md).

    ``neighbour_sigma`` is the std-dev (UV units, the square is 2 wide) of the offsets of the
    ``n_neighbours`` smoothness neighbours of each domain sample. ``match_weight_growth``
    multiplies ``weight_matches`` at each outlier drop (upstream uses 1.42; 1 = off). ``warmup``
    ramps the learning rate linearly over that many iterations (0 = off, as upstream): with
    the zero-initialised last layer, Adam's first full-size step moves the corners by ~0.2.
    ``jacobian``: ``analytic`` (default), ``jacrev``, ``jacfwd`` or ``fd``, see :func:`map_jacobian`.
    ``constraint_growth``: the cone and seam weights grow geometrically over the run, from
    ``weight_cones / constraint_growth`` (and likewise ``weight_seamless``) at the first iteration to the full
    weights at the last (1 = constant, as upstream). A continuation: with the seams loose h follows
    accurate matches far sooner, and the full weights at the end close the seams again (refine-map).
    ``neural_smoothness``: with neural surfaces, ``surface_map`` puts the smoothness term on the Jacobian of
    ``f_B o h o f_A^-1`` (:func:`surface_map_jacobian`), ``h`` on ``h``'s own (as with ``pl``).
    """

    iterations: int = 50_000
    lr: float = 1e-3
    warmup: int = 0
    n_matches: int = 128
    n_domain: int = 1024
    n_neighbours: int = 3
    neighbour_sigma: float = 0.02
    n_boundary: int = 128
    weight_matches: float = 1e4
    weight_fold: float = 1e6
    weight_cones: float = 1e6
    weight_seamless: float = 1e6
    weight_smooth: float = 0.1
    outlier_every: int = 10_000
    outlier_fraction: float = 0.2
    match_weight_growth: float = 1.0
    constraint_growth: float = 1.0
    checkpoint_every: int = 1_000
    jacobian: str = "analytic"
    neural_smoothness: str = "h"


@dataclass
class DistillResult:
    """The trained map and its history; ``losses[term]`` is ``(iterations,) float64`` of the
    unweighted term per iteration (``"total"`` is weighted)."""

    model: MapNet
    model_config: MapNetConfig
    params: DistillParams
    seed: int
    iterations: int
    completed: bool
    losses: dict
    remaining: np.ndarray
    match_weight: float
    seconds: float


def surface_map_jacobian(model, surf_a, surf_b, x: torch.Tensor, eps: float = 1e-3) -> torch.Tensor:
    """``(N,3,3)`` Jacobian of the surface-to-surface map ``f_B o warp o h o f_A^-1`` at ``f_A(x)``.

    ``d(f_B o warp o h)/dx`` by central differences (the composition is continuous across the
    seams, so the warp does not break the difference), times the pseudo-inverse of ``f_A``'s
    Jacobian (frozen, no gradient): the map's differential on A's tangent plane, extended by 0
    along A's normal.
    """
    e = torch.eye(2, dtype=x.dtype, device=x.device) * eps
    y = surf_b(seamless_warp(model(torch.cat([x + e[0], x - e[0], x + e[1], x - e[1]])))).reshape(4, len(x), 3)
    J_comp = torch.stack([(y[0] - y[1]) / (2 * eps), (y[2] - y[3]) / (2 * eps)], dim=2)  # (N,3,2)
    with torch.no_grad():
        pinv_a = torch.linalg.pinv(surf_a.jacobian(x).to(J_comp.dtype))  # (N,2,3)
    return J_comp @ pinv_a


def loss_terms(model, surf_b, p2d, q3d, x, x_nb, bp, bq, bpiv, bang, corners, jacobian="analytic",
               surf_a=None) -> dict:
    """The five unweighted loss terms (dict name -> scalar tensor) for one batch.

    With ``surf_a`` (neural surfaces) the smoothness term compares Jacobians of the
    surface-to-surface map (:func:`surface_map_jacobian`), otherwise those of ``h``.
    """
    pred = surf_b(seamless_warp(model(p2d)))
    xs = torch.cat([x, x_nb])
    J = map_jacobian(model, xs, jacobian)
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    if surf_a is not None:
        J = surface_map_jacobian(model, surf_a, surf_b, xs)
    J0 = J[: len(x)].repeat(len(x_nb) // len(x), 1, 1)
    hb = model(torch.cat([bp, bq]))
    return {
        "matches": match_loss(pred, q3d),
        "fold": fold_loss(det),
        "cones": cone_loss(model(corners), corners),
        "seamless": seam_loss(hb[len(bp):], hb[: len(bp)], bpiv, bang),
        "smooth": smooth_loss(J0, J[len(x):]),
    }


def _cosine_lr(params: DistillParams, it: int) -> float:
    """Cosine decay from ``lr`` to 0 over ``iterations``, after an optional linear warm-up."""
    warm = min(1.0, (it + 1) / params.warmup) if params.warmup > 0 else 1.0
    return warm * params.lr * 0.5 * (1.0 + math.cos(math.pi * it / max(params.iterations, 1)))


def _constraint_scale(params: DistillParams, it: int) -> float:
    """Factor on the cone and seam weights at iteration ``it``: ``1 / constraint_growth`` at the first,
    1 at the last, geometric in between."""
    return params.constraint_growth ** (it / max(params.iterations - 1, 1) - 1.0)


def match_errors(model, surf_b, p2d: torch.Tensor, q3d: torch.Tensor, chunk: int = 65536) -> np.ndarray:
    """Euclidean 3D error ``(k,) float64`` of every match under the current map (NaN -> inf)."""
    out = []
    with torch.no_grad():
        for i in range(0, len(p2d), chunk):
            pred = surf_b(seamless_warp(model(p2d[i : i + chunk])))
            out.append(torch.linalg.norm(pred - q3d[i : i + chunk], dim=1).double().cpu().numpy())
    err = np.concatenate(out) if out else np.zeros(0)
    return np.nan_to_num(err, nan=np.inf)


def distill(
    cut_a: CutSide,
    cut_b: CutSide,
    matches,
    params: DistillParams = DistillParams(),
    seed: int = 0,
    checkpoint_path=None,
    progress: bool = True,
    model_config: MapNetConfig = MapNetConfig(),
    stop_at: int | None = None,
    surfaces=None,
    initial_weights: np.ndarray | None = None,
    device=None,
) -> DistillResult:
    """Fit ``h`` so that ``f_B(warp(h(P_A(src)))) ~ tgt`` under the fold/cone/seam/smooth terms.

    Args:
        cut_a, cut_b: :class:`CutSide` of A and B; matches: :class:`Matches` (or a dict).
        checkpoint_path: written atomically every ``params.checkpoint_every`` iterations and
            at the end; when it exists, the run resumes from it (same result as uninterrupted).
        stop_at: return after this many iterations (checkpointed), as if killed there.
        surfaces: ``(f_A, f_B)`` neural surfaces (:class:`nssm.maps.neural_surface.FrozenSurface`) for
            ``surface: neural`` (``f_A`` may be None unless ``params.neural_smoothness`` is ``surface_map``);
            None maps against B's exact piecewise-linear layout.
        initial_weights: a flat parameter vector of a :class:`MapNet` of ``model_config`` (e.g. a
            distill-map artifact's ``h_weights``) to start from instead of the identity (the
            refine-map stage's warm start); a checkpoint, when one exists, still wins.
        device: where the loop runs (a :class:`torch.device` or its name; None: the CPU). The batches are drawn on
            the CPU either way, and the returned ``model`` is on the CPU (:mod:`nssm.accel`).
    Raises:
        DistillNaNError: a loss term became NaN/inf (names the iteration and the term).
    """
    t_start = time.perf_counter()
    dtype = torch.float32
    surf_a, surf_b = surfaces if surfaces is not None else (None, PLSurface(cut_b.uv, cut_b.faces, cut_b.xyz))
    if params.neural_smoothness == "surface_map" and surfaces is not None and surf_a is None:
        raise DistillError("neural_smoothness surface_map needs the neural surface f_A")
    surface_kind = "pl" if surfaces is None else "neural"
    device = torch.device("cpu" if device is None else device)
    p2d_np, q3d_np = match_points(cut_a, cut_b, matches)
    p2d = torch.as_tensor(p2d_np, dtype=dtype, device=device)
    q3d = torch.as_tensor(q3d_np, dtype=dtype, device=device)
    corners = torch.tensor(CORNERS, dtype=dtype, device=device)

    def place_surfaces(where):  # a neural surface's weights go where h trains (PLSurface follows its queries)
        for surf in (surf_a, surf_b):
            if hasattr(surf, "to"):
                surf.to(where)

    place_surfaces(device)

    # what a checkpoint must agree on besides the settings: the start (identity or which warm-start
    # weights) and the matches themselves, so a resumed run never continues another run's optimisation
    import hashlib

    start_id = ("identity" if initial_weights is None
                else hashlib.sha256(np.ascontiguousarray(initial_weights, dtype=np.float32).tobytes()).hexdigest()[:16])
    matches_sha = hashlib.sha256(np.ascontiguousarray(p2d_np).tobytes() + np.ascontiguousarray(q3d_np).tobytes()).hexdigest()[:16]
    torch.manual_seed(seed)
    model = MapNet(model_config)
    if initial_weights is not None:
        flat = torch.as_tensor(np.asarray(initial_weights), dtype=dtype)
        n_expected = sum(p.numel() for p in model.parameters())
        if flat.numel() != n_expected:
            raise DistillError(f"initial weights have {flat.numel()} values, the map network {n_expected}")
        torch.nn.utils.vector_to_parameters(flat, model.parameters())
    model.to(device)
    opt = torch.optim.Adam(model.parameters(), lr=params.lr)
    gen = torch.Generator().manual_seed(seed + 1)
    rng = np.random.default_rng(seed)
    remaining = np.ones(len(p2d), dtype=bool)
    match_weight = params.weight_matches
    curves = {t: [] for t in (*TERMS, "total")}
    start = 0
    if checkpoint_path is not None and os.path.exists(checkpoint_path):
        from nssm.checkpoint import load_checkpoint  # weights only: a planted checkpoint runs no code

        ck = load_checkpoint(checkpoint_path, DistillError)
        same = (
            ck["seed"] == seed
            # a setting added since the checkpoint was written counts at its default (the behaviour before it)
            and {**dataclasses.asdict(DistillParams()), **ck["params"]} == dataclasses.asdict(params)
            and ck["model_config"] == dataclasses.asdict(model_config)
            and ck["n_matches"] == len(p2d)
            and ck.get("surface", "pl") == surface_kind
            and ck.get("start", "identity") == start_id
            and ck.get("matches_sha", "") in ("", matches_sha)
        )
        if not same:
            raise DistillError(
                f"{checkpoint_path}: checkpoint from a different run (seed, params, model or matches differ); "
                "delete it to start afresh"
            )
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        gen.set_state(ck["torch_rng"])
        rng.bit_generator.state = ck["numpy_rng"]
        remaining, match_weight, start = ck["remaining"].numpy().astype(bool), ck["match_weight"], ck["iteration"]
        curves = {k: v.tolist() for k, v in ck["losses"].items()}
        log.info("resuming %s at iteration %d", checkpoint_path, start)

    def state(it):  # tensors (on the CPU, so it resumes on either device) and plain values only (read with weights_only)
        return {
            "model": to_cpu(model.state_dict()),
            "model_config": dataclasses.asdict(model_config),
            "optimizer": to_cpu(opt.state_dict()),
            "torch_rng": gen.get_state(),
            "numpy_rng": rng.bit_generator.state,
            "remaining": torch.from_numpy(remaining.copy()),
            "match_weight": float(match_weight),
            "iteration": int(it),
            "seed": int(seed),
            "params": dataclasses.asdict(params),
            "n_matches": int(len(p2d)),
            "surface": surface_kind,
            "start": start_id,
            "matches_sha": matches_sha,
            "losses": {k: torch.tensor(v, dtype=torch.float64) for k, v in curves.items()},
        }

    end = params.iterations if stop_at is None else min(stop_at, params.iterations)
    bar = range(start, end)
    if progress:
        from tqdm import tqdm

        bar = tqdm(bar, initial=start, total=end, desc="distill", mininterval=2.0)
    weights = dict(
        fold=params.weight_fold, cones=params.weight_cones, seamless=params.weight_seamless, smooth=params.weight_smooth
    )
    it = start
    for it in bar:
        if params.outlier_every and it > 0 and it % params.outlier_every == 0 and params.outlier_fraction > 0:
            idx = np.flatnonzero(remaining)
            n_drop = min(int(round(params.outlier_fraction * len(idx))), len(idx) - 1)
            if n_drop > 0:
                err = match_errors(model, surf_b, p2d[idx], q3d[idx])
                remaining[idx[np.argsort(-err, kind="stable")[:n_drop]]] = False
                match_weight *= params.match_weight_growth
                log.info("iteration %d: dropped %d matches, %d remain", it, n_drop, int(remaining.sum()))
        for g in opt.param_groups:
            g["lr"] = _cosine_lr(params, it)
        idx = np.flatnonzero(remaining)
        batch = rng.choice(idx, size=params.n_matches, replace=len(idx) < params.n_matches)
        x = torch.rand(params.n_domain, 2, generator=gen, dtype=dtype) * 2 - 1
        x_nb = x.repeat(params.n_neighbours, 1)
        x_nb = (x_nb + params.neighbour_sigma * torch.randn(x_nb.shape, generator=gen, dtype=dtype)).clamp(-1, 1)
        # drawn on the CPU's generator (the same batches on any device), then moved (a no-op on the CPU)
        x, x_nb, bp, bq, bpiv, bang = (t.to(device) for t in (x, x_nb, *sample_boundary_twins(params.n_boundary, gen, dtype)))
        terms = loss_terms(model, surf_b, p2d[batch], q3d[batch], x, x_nb, bp, bq, bpiv, bang, corners, params.jacobian,
                            surf_a=surf_a if params.neural_smoothness == "surface_map" else None)
        for name, value in terms.items():
            if not torch.isfinite(value):
                raise DistillNaNError(it, name, float(value.detach()))
        scale = _constraint_scale(params, it)
        total = match_weight * terms["matches"] + sum(
            weights[k] * (scale if k in ("cones", "seamless") else 1.0) * terms[k] for k in weights)
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        for name, value in terms.items():
            curves[name].append(float(value.detach()))
        curves["total"].append(float(total.detach()))
        if checkpoint_path is not None and params.checkpoint_every and (it + 1) % params.checkpoint_every == 0:
            save_checkpoint(checkpoint_path, state(it + 1))
        progress_tick("distill", it + 1, end)
    done = max(it + 1, start) if end > start else start
    if checkpoint_path is not None:
        save_checkpoint(checkpoint_path, state(done))
    model.cpu()  # maps are read off on the CPU, whatever the loop ran on
    place_surfaces("cpu")
    return DistillResult(
        model=model,
        model_config=model_config,
        params=params,
        seed=seed,
        iterations=done,
        completed=done >= params.iterations,
        losses={k: np.asarray(v, dtype=np.float64) for k, v in curves.items()},
        remaining=remaining,
        match_weight=match_weight,
        seconds=time.perf_counter() - t_start,
    )


# ----------------------------------------------------------------------------- extraction


def first_copies(vertex_origin: np.ndarray, n_closed: int) -> np.ndarray:
    """``(n_closed,) int64``: the lowest cut-vertex id of each closed vertex (-1 if none)."""
    first = np.full(n_closed, -1, dtype=np.int64)
    ids = np.arange(len(vertex_origin))[::-1]
    first[vertex_origin[ids]] = ids  # reversed: the lowest id is written last
    return first


def _apply(h, uv: np.ndarray) -> np.ndarray:
    dtype = next(h.parameters()).dtype if isinstance(h, nn.Module) else torch.float32
    with torch.no_grad():
        return h(torch.as_tensor(uv, dtype=dtype)).double().numpy()


def extract_maps(h, cut_a: CutSide, cut_b: CutSide, n_closed_a: int, n_closed_b: int, *,
                 untangle_folds: bool = False) -> dict:
    """Vertex-to-surface maps A->B and B->A from the distilled ``h``.

    A->B: the first cut copy of each closed A vertex through ``h`` and :func:`seamless_warp`,
    located in B's layout. B->A (pull-back): all cut A vertices through ``h`` *without* the
    warp (the mapped disk then is one connected fundamental domain, so seam-crossing
    triangles stay small); each B vertex's uv and its 8 orbifold images are located among
    the mapped A triangles; the first image (and, per the paper, the first triangle) that
    contains it wins, else the most-inside candidate.

    Returns dict: ``map_ab_face (nA,) int64``, ``map_ab_bary (nA,3) float64`` (B's faces),
    ``map_ba_face (nB,)``, ``map_ba_bary (nB,3)`` (A's faces), ``n_flipped`` (mapped A
    triangles with signed area <= 0), ``n_overlap`` (B vertices strictly inside >= 2 mapped
    triangles over all images), ``n_unlocated`` (B vertices inside none; nearest used),
    ``n_warped`` (A vertices that ``h`` sent outside the square), ``mapped_uv_a (n_cut_a,2)``.

    With ``untangle_folds`` the mapped A vertices are first repaired where h folds
    (:func:`nssm.maps.untangle.untangle`, the cut's boundary held, A's layout as the reference): then
    ``n_flipped`` counts what is left, ``untangle`` holds the repair's :class:`UntangleReport` and
    ``mapped_uv_a`` the repaired positions the maps were read from.

    When ``h`` does not fix the corners exactly, B's cone vertices (the orbifold's fixed
    points) fall in the small gap of the mapped fundamental domain: expect a few
    ``n_unlocated`` (the nearest triangle is used) and an ``n_overlap`` of ~1 there.
    """
    first_a, first_b = first_copies(cut_a.vertex_origin, n_closed_a), first_copies(cut_b.vertex_origin, n_closed_b)
    if (first_a < 0).any() or (first_b < 0).any():
        raise DistillError("some closed vertices have no cut copy (wrong n_closed or vertex_origin)")
    surf_b = PLSurface(cut_b.uv, cut_b.faces, cut_b.xyz)
    z = _apply(h, cut_a.uv)  # (n_cut_a,2), unwarped
    repair = None
    if untangle_folds:
        from nssm.maps.untangle import untangle

        z, repair = untangle(z, cut_a.faces, cut_a.uv)
    za = z[first_a]
    n_warped = int((np.abs(za) > 1).any(axis=1).sum())
    ya = seamless_warp(torch.as_tensor(za)).numpy()
    ab_face, ab_bary = surf_b.locate(ya)

    signed = signed_areas(z, cut_a.faces)
    loc = TriangleLocator(z, cut_a.faces)
    images = orbifold_images(cut_b.uv[first_b])  # (9,nB,2)
    best_face = np.full(n_closed_b, -1, np.int64)
    best_bary = np.zeros((n_closed_b, 3))
    best_score = np.full(n_closed_b, -np.inf)
    hits = np.zeros(n_closed_b, np.int64)
    found = np.zeros(n_closed_b, bool)
    for img in images:
        f, b, s = loc.locate(img)
        hits += loc.hit_counts(img)
        take = ~found & (s >= -1e-9) | (~found & (s > best_score))
        best_face[take], best_bary[take], best_score[take] = f[take], b[take], s[take]
        found |= s >= -1e-9
    missing = np.flatnonzero(best_face < 0)
    if len(missing):  # no mapped triangle near any image (h shrank or folded away from them): the nearest one
        best_face[missing], best_bary[missing] = _nearest_triangle(z, cut_a.faces, images[:, missing])
    best_bary = clip_barycentrics(np.nan_to_num(best_bary), floor=1e-300)
    return {
        "map_ab_face": ab_face,
        "map_ab_bary": ab_bary,
        "map_ba_face": best_face,
        "map_ba_bary": best_bary,
        "n_flipped": int((signed <= 0).sum()),
        "n_overlap": int((hits > 1).sum()),
        "n_unlocated": int((~found).sum()),
        "n_warped": n_warped,
        "mapped_uv_a": z,
        "untangle": repair,
    }


def _nearest_triangle(z: np.ndarray, faces: np.ndarray, images: np.ndarray):
    """For points with orbifold ``images (9,k,2)`` that no mapped triangle of ``z`` is a candidate for: the mapped
    triangle whose centroid is nearest any of the images, and the image's barycentric coordinates in it
    (outside it: clipped later). ``(face (k,), bary (k,3))``."""
    from scipy.spatial import cKDTree

    n_img, k = images.shape[:2]
    dist, face = cKDTree(z[faces].mean(axis=1)).query(images.reshape(-1, 2))
    pick = dist.reshape(n_img, k).argmin(axis=0)
    face = face.reshape(n_img, k)[pick, np.arange(k)]
    p = images[pick, np.arange(k)]
    a, b, c = (z[faces[face, i]] for i in range(3))
    m = np.stack([b - a, c - a], axis=2)  # (k,2,2)
    with np.errstate(all="ignore"):
        uv = np.linalg.solve(m, (p - a)[..., None])[..., 0]
    bary = np.column_stack([1 - uv.sum(1), uv])
    return face, np.where(np.isfinite(bary), bary, 1.0 / 3.0)


# The loss curves an artifact of a distillation stores, one dataset loss_<term> each.
LOSS_TERMS = ("matches", "fold", "cones", "seamless", "smooth", "total")


class SurfaceInputError(NssmError):
    """surface: neural without the neural-surface artifacts."""


def read_cut_side(path):
    """A cut-slim artifact as a :class:`nssm.maps.distill.CutSide`, and the artifact."""
    from nssm.artifact import read_artifact

    a = read_artifact(path, "cut-slim")
    return cut_side(a), a


def cut_side(arrays) -> CutSide:
    """A :class:`CutSide` from cut-slim's arrays (an artifact, or :func:`nssm.param.square.square_layout`'s dict)."""
    return CutSide(arrays["uv"], arrays["faces"], arrays["xyz"], arrays["vertex_origin"], arrays["twins"],
                   arrays["twin_pivot"], arrays["twin_angle"])


# what distill-map and refine-map report of the map they extract (extract_maps)
MAP_STATS = ("n_flipped", "n_overlap", "n_unlocated", "n_warped")
DENSE_MAP_KEYS = ("map_ab_face", "map_ab_bary", "map_ba_face", "map_ba_bary")


def map_stats(maps: dict) -> dict:
    """The attributes an artifact records of :func:`extract_maps`'s result: :data:`MAP_STATS`, plus the
    ``untangle_*`` report of the repair where it ran."""
    stats = {k: int(maps[k]) for k in MAP_STATS}
    if maps["untangle"] is not None:
        stats.update(maps["untangle"].as_attrs())
    return stats


def map_net_config(artifact) -> MapNetConfig:
    """The :class:`MapNetConfig` a distill-map or refine-map artifact recorded (attr ``h_config_json``)."""
    return MapNetConfig(**json.loads(artifact.attrs["h_config_json"]))


def stored_map_net(artifact) -> MapNet:
    """The h a distill-map or refine-map artifact stored: its network rebuilt with ``h_weights``."""
    h = MapNet(map_net_config(artifact))
    torch.nn.utils.vector_to_parameters(torch.as_tensor(artifact["h_weights"], dtype=torch.float32), h.parameters())
    return h


def distilled_maps(artifact, cut_a_path, cut_b_path, untangle: bool) -> tuple[dict, dict, np.ndarray]:
    """A distill-map artifact's maps as refine-map stores them where it keeps them: ``(arrays, stats, cones_b)``,
    with :data:`DENSE_MAP_KEYS`, ``mapped_uv_a`` and ``h_weights``, their :func:`map_stats`, and B's cones. With
    ``untangle`` the maps are read off its h again with the folds repaired (refine-map's ``untangle``), so they
    compare with refined maps extracted the same way."""
    from nssm.artifact import read_artifact

    if untangle:
        cut_a, art_a = read_cut_side(cut_a_path)
        cut_b, art_b = read_cut_side(cut_b_path)
        maps = extract_maps(stored_map_net(artifact), cut_a, cut_b, int(art_a["vertex_origin"].max()) + 1,
                            int(art_b["vertex_origin"].max()) + 1, untangle_folds=True)
        arrays = {k: maps[k] for k in DENSE_MAP_KEYS + ("mapped_uv_a",)} | {"h_weights": artifact["h_weights"]}
        return arrays, map_stats(maps), np.asarray(json.loads(art_b.attrs["cones"]), np.int64)
    cones_b = np.asarray(json.loads(read_artifact(cut_b_path, "cut-slim", fields=[]).attrs["cones"]), np.int64)
    return ({k: artifact[k] for k in DENSE_MAP_KEYS + ("mapped_uv_a", "h_weights")},
            {k: int(artifact.attrs[k]) for k in MAP_STATS}, cones_b)


def result_arrays(result: DistillResult, cut_a: CutSide, cut_b: CutSide, n_a: int, n_b: int, *,
                  untangle_folds: bool = False) -> tuple[dict, dict]:
    """What an artifact stores of a trained h: the dense maps both ways (:func:`extract_maps`), the loss
    curves, h of A's cut vertices and h's weights; and the maps' statistics (:data:`MAP_STATS`, plus the
    ``untangle_*`` attributes of the repair with ``untangle_folds``)."""
    maps = extract_maps(result.model, cut_a, cut_b, n_a, n_b, untangle_folds=untangle_folds)
    arrays = {k: maps[k] for k in DENSE_MAP_KEYS}
    arrays.update({f"loss_{t}": np.asarray(result.losses[t], dtype=np.float64) for t in LOSS_TERMS})
    arrays["mapped_uv_a"] = np.asarray(maps["mapped_uv_a"], dtype=np.float64)
    arrays["h_weights"] = torch.nn.utils.parameters_to_vector(result.model.parameters()).detach().numpy().astype(np.float32)
    return arrays, map_stats(maps)
