"""Seamless parameterisation of a cut mesh onto the square: Tutte init, then SLIM.

Steps (see :func:`parameterise`):

1. Scale the 3D mesh by ``C = sqrt(4 / area)`` so its area equals the square's (4); SLIM's
   symmetric Dirichlet energy is then minimal (4) at an isometry and distortion numbers are
   comparable across shapes.
2. Uniform-weight Tutte embedding with the boundary fixed on the square. Tutte's theorem
   guarantees a flip-free embedding for a convex boundary (our cut paths are shortest paths,
   so no interior edge joins two vertices of one square side, the case where a weakly convex
   boundary could degenerate). A cotan-harmonic init can flip on obtuse triangles; libigl
   2.6.3 has no ``tutte``, so we solve the sparse system with scipy.
3. SLIM (libigl, symmetric Dirichlet) from that init, with the boundary constrained. libigl
   enforces the constraint as a soft penalty (``soft_p``), so the boundary drifts by a tiny
   amount: we record the drift, then snap the boundary back exactly onto the square.
4. Checks, enforced: no flipped triangle (else fall back to Tutte; if Tutte flips too, raise),
   boundary exactly on the square, corners at the cones, twins consistent to 1e-9.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from nssm.param.cut import CORNER_A, CORNER_B, CORNER_B2, CORNER_C, TWIN_TOLERANCE, SquareCut, twin_residual
from nssm.errors import NssmError
from nssm.geometry.triangles import face_areas, face_normals, signed_areas

log = logging.getLogger(__name__)

SQUARE_AREA = 4.0
PERCENTILES = (50, 90, 95, 99)


class ParameterisationError(NssmError):
    """No valid (flip-free, seamless) parameterisation could be computed."""


@dataclass(frozen=True)
class ParamReport:
    """Checks and statistics of a parameterisation (plain numbers, JSON-able via :meth:`as_dict`).

    Distortion statistics are dicts ``{"mean", "max", "p50", "p90", "p95", "p99"}`` over faces;
    ``mean`` is area-weighted (3D area). ``area_distortion`` is ``max(r, 1/r)`` with ``r`` the
    UV/3D area ratio of a face (3D scaled to area 4); ``conformal_distortion`` is
    ``sigma_max / sigma_min`` of the face Jacobian; both are 1 for a perfect face.
    ``symmetric_dirichlet`` is the area-weighted mean of
    ``s1^2 + s2^2 + s1^-2 + s2^-2`` (4 for an isometry) of the returned map;
    ``slim_energy`` holds it before SLIM and after each SLIM iteration (of the last attempt,
    also when the result fell back to Tutte); ``boundary_drift`` is how far libigl's soft
    boundary constraint let the boundary move before it was snapped back;
    ``tutte_min_signed_area`` shows how close the initialisation came to the double-precision
    limit (areas ~1e-30 are common on humans: Tutte crushes limbs).
    """

    n_flipped: int
    min_signed_area: float
    boundary_max_error: float
    boundary_drift: float
    corner_max_error: float
    twin_max_error: float
    area_distortion: dict
    conformal_distortion: dict
    symmetric_dirichlet: float
    tutte_symmetric_dirichlet: float
    tutte_min_signed_area: float
    slim_iterations: int
    slim_energy: tuple
    slim_soft_p: float
    fallback: bool
    fallback_reason: str
    scale: float
    tutte_seconds: float
    slim_seconds: float

    def as_dict(self) -> dict:
        d = asdict(self)
        d["slim_energy"] = list(self.slim_energy)
        return d


@dataclass(frozen=True)
class Parameterisation:
    """``uv (n_cut,2) float64`` per cut vertex (``SquareCut`` numbering), ``uv_tutte`` the
    initialisation, ``scale`` the factor C applied to the 3D mesh, and the :class:`ParamReport`."""

    uv: np.ndarray
    uv_tutte: np.ndarray
    scale: float
    report: ParamReport


def tutte_embedding(F: np.ndarray, n_vertices: int, b: np.ndarray, bc: np.ndarray, V: np.ndarray | None = None,
                    reweight_iterations: int = 0, min_relative_area: float = 1e-8) -> np.ndarray:
    """Tutte embedding: each free vertex a convex combination of its neighbours, boundary fixed.

    Starts with uniform weights. With ``V (n,3)`` and ``reweight_iterations > 0`` the weights are
    then reweighted by the local stretch (Yoshizawa et al. 2004): ``w_ij /= sigma_j`` with
    ``sigma_j = sqrt(3D area / UV area)`` of vertex j's one-ring, so crushed regions pull less and
    expand. Positive weights on a convex boundary keep every solve flip-free in exact arithmetic
    (Floater), but uniform Tutte crushes protrusions far from the cut (limbs) exponentially,
    below double precision: 2-3 reweightings lift the smallest triangles of FAUST humans from
    0 (degenerate, sometimes flipped by rounding) to ~1e-14. Iterations stop once the smallest UV
    triangle exceeds ``min_relative_area`` times the mean; the iterate with the fewest flipped, then
    the least crushed, triangles is returned.

    Args: ``F (m,3) int64``, fixed vertices ``b (k,) int64`` at ``bc (k,2) float64``.
    Returns ``uv (n,2) float64``.
    """
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    e = np.concatenate([e, e[:, ::-1]])  # directed: row i's weight of neighbour j
    n = n_vertices
    w = np.ones(len(e))
    free = np.ones(n, dtype=bool)
    free[b] = False
    fi = np.flatnonzero(free)
    if V is not None:
        ring3 = np.zeros(n)
        area3 = face_areas(V, F)
        for k in range(3):
            np.add.at(ring3, F[:, k], area3)
        ring3 /= ring3.sum()
    best, best_key = None, None
    for iteration in range(reweight_iterations + 1):
        W = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
        L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
        uv = np.zeros((n, 2))
        uv[b] = bc
        uv[fi] = splu(L[fi][:, fi].tocsc()).solve(-L[fi][:, b] @ bc)
        if V is None:
            return uv
        area2 = signed_areas(uv, F)
        # Rounding can flip crushed triangles and a reweighting can make that worse (SHREC'07 284:
        # 0 flips after 2 reweightings, 11 after 10), so the least-flipped, then least-crushed, iterate wins.
        key = (int((area2 <= 0).sum()), -float(area2.min()))
        if best_key is None or key < best_key:
            best, best_key = uv, key
        if iteration == reweight_iterations or area2.min() > min_relative_area * SQUARE_AREA / len(F):
            break
        ring2 = np.zeros(n)
        for k in range(3):
            np.add.at(ring2, F[:, k], np.maximum(area2, 0.0))
        ring2 /= ring2.sum()
        sigma = np.sqrt(ring3 / np.maximum(ring2, 1e-300))
        sigma = np.clip(sigma / np.median(sigma), 1e-8, 1e8)  # one step may not over-correct wildly
        w = w / sigma[e[:, 1]]
        w /= w.max()
    return best


class _Jacobians:
    """Per-face 3D->UV Jacobians of a fixed 3D mesh; the 3D frames are computed once, since
    SLIM's energy is evaluated after every iteration."""

    def __init__(self, V: np.ndarray, F: np.ndarray):
        self.F = F
        p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        e1, e2 = p1 - p0, p2 - p0
        l1 = np.linalg.norm(e1, axis=1)
        x = e1 / l1[:, None]
        nrm = face_normals(V, F)  # = cross(e1, e2)
        self.area = face_areas(V, F)
        y = np.cross(nrm / (2 * self.area)[:, None], x)
        # the triangle in its own plane: q0=(0,0), q1=(l1,0), q2=(e2.x, e2.y)
        a, b, d = l1, np.einsum("ij,ij->i", e2, x), np.einsum("ij,ij->i", e2, y)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.Qinv = np.stack([np.stack([1 / a, -b / (a * d)], 1), np.stack([0 * a, 1 / d], 1)], 1)

    def singular_values(self, uv: np.ndarray) -> np.ndarray:
        """``(m,2)`` singular values, largest first (closed form for 2x2 matrices)."""
        F = self.F
        D = np.stack([uv[F[:, 1]] - uv[F[:, 0]], uv[F[:, 2]] - uv[F[:, 0]]], axis=2)  # columns
        J = np.einsum("mij,mjk->mik", D, self.Qinv)
        J[~np.isfinite(J).all(axis=(1, 2))] = 0.0  # degenerate 3D face or non-finite UV
        E, Fm = (J[:, 0, 0] + J[:, 1, 1]) / 2, (J[:, 0, 0] - J[:, 1, 1]) / 2
        G, H = (J[:, 1, 0] + J[:, 0, 1]) / 2, (J[:, 1, 0] - J[:, 0, 1]) / 2
        q, r = np.hypot(E, H), np.hypot(Fm, G)
        return np.stack([q + r, np.abs(q - r)], axis=1)

    def symmetric_dirichlet(self, uv: np.ndarray) -> float:
        s = self.singular_values(uv)
        with np.errstate(divide="ignore"):
            e = (s**2).sum(axis=1) + (1.0 / s**2).sum(axis=1)
        return float(np.average(e, weights=self.area))


def jacobian_singular_values(V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Singular values ``(m,2) float64`` (largest first) of each face's 3D->UV Jacobian."""
    return _Jacobians(V, F).singular_values(uv)


def symmetric_dirichlet(V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> float:
    """Area-weighted mean symmetric Dirichlet energy (4 at an isometry)."""
    return _Jacobians(V, F).symmetric_dirichlet(uv)


def _stats(values: np.ndarray, weights: np.ndarray) -> dict:
    out = {"mean": float(np.average(values, weights=weights)), "max": float(values.max())}
    for p, v in zip(PERCENTILES, np.percentile(values, PERCENTILES)):
        out[f"p{p}"] = float(v)
    return out


def distortion_stats(V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> tuple[dict, dict]:
    """``(area_distortion, conformal_distortion)`` statistics; see :class:`ParamReport`."""
    s = jacobian_singular_values(V, F, uv)
    w = face_areas(V, F)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = s[:, 0] * s[:, 1]
        area = np.maximum(r, 1.0 / r)
        conformal = s[:, 0] / s[:, 1]
    return _stats(area, w), _stats(conformal, w)


def _boundary_conditions(cut: SquareCut):
    return np.asarray(cut.boundary, np.int64), np.asarray(cut.boundary_uv, np.float64)


def _run_slim(V, F, uv0, b, bc, max_iters, rel_tol, window, soft_p):
    """SLIM one iteration per call so that we can record the energy and stop when it stalls.

    Stops when the energy fell by less than ``rel_tol`` per iteration, on average over the
    last ``window`` iterations: single iterations are too noisy a signal (SLIM's decrease
    comes in bursts while crowded regions unfold).
    """
    import igl  # lazy: libigl is only needed here

    data = igl.slim_precompute(
        np.asfortranarray(V, dtype=np.float64),
        np.asfortranarray(F, dtype=np.int32),
        np.asfortranarray(uv0, dtype=np.float64),
        igl.MappingEnergyType.SYMMETRIC_DIRICHLET,
        np.ascontiguousarray(b, dtype=np.int32),
        np.asfortranarray(bc, dtype=np.float64),
        float(soft_p),
    )
    jac = _Jacobians(V, F)
    energies = [jac.symmetric_dirichlet(uv0)]
    uv = uv0
    for _ in range(max_iters):
        uv = np.array(igl.slim_solve(data, 1), dtype=np.float64)[:, :2]
        energies.append(jac.symmetric_dirichlet(uv))
        if not np.isfinite(energies[-1]):
            break
        if len(energies) > window and energies[-1 - window] - energies[-1] <= window * rel_tol * energies[-1]:
            break
    return uv, energies


def _scaled_disk(cut: SquareCut):
    """The cut mesh scaled to the square's area, and its boundary conditions: ``(scale, V, F, b, bc)``."""
    scale = float(np.sqrt(SQUARE_AREA / float(face_areas(cut.V, cut.F).sum())))
    b, bc = _boundary_conditions(cut)
    return scale, cut.V * scale, np.asarray(cut.F, np.int64), b, bc


def tutte_start_flips(cut: SquareCut, tutte_reweight_iterations: int = 10) -> int:
    """Flipped or degenerate triangles of :func:`parameterise`'s Tutte start for ``cut`` (0: it can go on to SLIM)."""
    _, V, F, b, bc = _scaled_disk(cut)
    uv = tutte_embedding(F, len(V), b, bc, V=V, reweight_iterations=tutte_reweight_iterations)
    return int((signed_areas(uv, F) <= 0).sum())


def parameterise(
    cut: SquareCut,
    max_iters: int = 150,
    rel_tol: float = 3e-3,
    window: int = 10,
    soft_p: float = 1e8,
    use_slim: bool = True,
    tutte_reweight_iterations: int = 10,
) -> Parameterisation:
    """Flip-free, seamless parameterisation of a :class:`SquareCut` onto [-1,1]^2.

    Args:
        cut: the disk from :func:`nssm.param.cut.cut_to_square`.
        max_iters: SLIM iteration cap; it stops earlier when the energy fell by less than
            ``rel_tol`` (relative) per iteration over the last ``window`` iterations. A
            Tutte start crushes protrusions (limbs) exponentially, so SLIM needs tens of
            iterations to unfold them: 60-130 on FAUST humans with the defaults, ending
            within ~10 % of the energy reached after 300 iterations.
        soft_p: libigl's boundary penalty weight (libigl only has soft constraints). With
            1e5 the boundary drifts by ~1e-3 and snapping it back flipped a thin triangle on
            SHREC'07 shapes; 1e8 drifts by ~1e-6 at the same energy and speed.
        use_slim: False returns the Tutte embedding (for debugging and comparisons).
        tutte_reweight_iterations: stretch reweightings of the Tutte start (see
            :func:`tutte_embedding`); 0 gives the uniform Tutte embedding.
    Raises:
        ParameterisationError: even the Tutte embedding has flipped triangles, or the
            boundary / twin checks fail.
    """
    scale, V, F, b, bc = _scaled_disk(cut)

    t0 = time.perf_counter()
    uv_tutte = tutte_embedding(F, len(V), b, bc, V=V, reweight_iterations=tutte_reweight_iterations)
    tutte_seconds = time.perf_counter() - t0
    tutte_sa = signed_areas(uv_tutte, F)
    tutte_flips = int((tutte_sa <= 0).sum())
    if tutte_flips:
        tiny = int((np.abs(tutte_sa) < 1e-25).sum())
        raise ParameterisationError(
            f"the Tutte embedding has {tutte_flips} flipped or degenerate triangles (min signed area "
            f"{tutte_sa.min():.3g}; {tiny} triangles below 1e-25): Tutte crushes parts far from the cut "
            "(long protrusions) exponentially, below double precision, and the stretch reweighting did not "
            "recover it; raise cut_slim.tutte_reweight_iterations, or cones nearer the extremities avoid it"
        )

    fallback, reason, energies, drift = False, "", [symmetric_dirichlet(V, F, uv_tutte)], 0.0
    uv, used_p = uv_tutte, 0.0
    t0 = time.perf_counter()
    if use_slim:
        # snapping a drifted boundary can flip a thin boundary triangle; a stiffer penalty
        # (less drift) is then retried once before giving up on SLIM
        for used_p in (soft_p, soft_p * 1e3):
            uv_slim, energies = _run_slim(V, F, uv_tutte, b, bc, max_iters, rel_tol, window, used_p)
            drift = float(np.abs(uv_slim[b] - bc).max())
            uv_slim[b] = bc  # snap the soft-constrained boundary back onto the square
            sa = signed_areas(uv_slim, F)
            if not np.isfinite(uv_slim).all():
                reason = "SLIM returned non-finite coordinates"
            elif (sa <= 0).any():
                reason = f"SLIM (+ boundary snap) left {int((sa <= 0).sum())} flipped triangles"
            else:
                uv, reason = uv_slim, ""
                break
            log.warning("%s with soft_p=%g", reason, used_p)
        if reason:
            fallback = True
            log.warning("falling back to the Tutte embedding")
    slim_seconds = time.perf_counter() - t0

    sa = signed_areas(uv, F)
    n_flipped = int((sa <= 0).sum())
    boundary_err = float(np.abs(uv[b] - bc).max())
    on_square = float(np.abs(np.abs(uv[b]).max(axis=1) - 1.0).max())
    corner_err = float(np.abs(uv[cut.corners] - np.stack([CORNER_A, CORNER_B, CORNER_C, CORNER_B2])).max())
    twin_err = twin_residual(uv, cut)
    if n_flipped:
        raise ParameterisationError(f"internal: {n_flipped} flipped triangles in the final parameterisation")
    if max(boundary_err, on_square, corner_err) > 1e-12:
        raise ParameterisationError(
            f"boundary off the square: {boundary_err:.3g} from its arc-length position, "
            f"{on_square:.3g} off the square, corners off by {corner_err:.3g}"
        )
    if twin_err > TWIN_TOLERANCE:
        raise ParameterisationError(f"boundary twins inconsistent by {twin_err:.3g} (> {TWIN_TOLERANCE})")

    area_stats, conformal_stats = distortion_stats(V, F, uv)
    report = ParamReport(
        n_flipped=n_flipped,
        min_signed_area=float(sa.min()),
        boundary_max_error=boundary_err,
        boundary_drift=drift,
        corner_max_error=corner_err,
        twin_max_error=twin_err,
        area_distortion=area_stats,
        conformal_distortion=conformal_stats,
        symmetric_dirichlet=symmetric_dirichlet(V, F, uv),
        tutte_symmetric_dirichlet=energies[0],
        tutte_min_signed_area=float(tutte_sa.min()),
        slim_iterations=len(energies) - 1,
        slim_energy=tuple(float(e) for e in energies),
        slim_soft_p=float(used_p),
        fallback=fallback,
        fallback_reason=reason,
        scale=scale,
        tutte_seconds=tutte_seconds,
        slim_seconds=slim_seconds,
    )
    return Parameterisation(uv=uv, uv_tutte=uv_tutte, scale=scale, report=report)
