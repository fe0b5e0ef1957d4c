"""Local untangling of a distilled map's flipped triangles.

The network h is smooth but not injective by construction: the fold loss only discourages flips, so a
few mapped triangles of A (tens on a FAUST pair, hundreds on a hard TOSCA pair) end with negative area in
the square, and where they fold, points of B are covered twice or not at all. The dense maps the stages
store are read off h at A's cut vertices, so they can be repaired there without touching h: the free
vertices around each fold are moved to minimise Garanzha et al.'s foldover-free energy (SIGGRAPH 2021)
with everything else held; where one ring of neighbours is not room enough, the hole grows a ring at a
time. Vertices on the cut's boundary never move, so the seams stay exactly as seamless as h made them; a
fold that needs them to move (h folds where it crosses the square's edge) is left and counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from nssm.geometry.topology import boundary_vertices
from nssm.geometry.triangles import signed_areas


@dataclass(frozen=True)
class UntangleReport:
    flipped_before: int  # what is left is the caller's n_flipped
    moved: int  # vertices placed again
    rings: int  # the widest hole's rings around the folds
    max_displacement: float  # in the square's units (side 2)

    def as_attrs(self, prefix: str = "untangle_") -> dict:
        return {prefix + k: v for k, v in self.__dict__.items()}


def _folds(vertex_faces: sp.csr_matrix, flipped: np.ndarray) -> list[np.ndarray]:
    """The flipped triangles ``flipped (k,)`` grouped by shared vertices, as indices into ``flipped``;
    ``vertex_faces (n, m)`` is the mesh's vertex-face incidence."""
    from scipy.sparse.csgraph import connected_components

    if len(flipped) == 0:
        return []
    inc = vertex_faces[:, flipped]
    count, label = connected_components((inc.T @ inc) > 0, directed=False)
    return [np.flatnonzero(label == c) for c in range(count)]


class _FoldEnergy:
    """Garanzha et al.'s foldover-free energy (SIGGRAPH 2021), its shape part: per triangle
    ``tr(J^T J) / chi(det J, eps)`` with ``chi(D, eps) = (D + sqrt(eps^2 + D^2)) / 2``, J the map of the
    reference triangle onto the current one, weighted by the reference area. It is finite for flipped
    triangles (unlike a barrier), and as eps falls it pushes every det J positive; it is scale-free, so the
    held vertices set the hole's size."""

    def __init__(self, z, F, ref_uv, faces, free_idx):
        self.z = z.copy()
        self.F = F[faces]
        self.free = free_idx
        e1, e2 = ref_uv[self.F[:, 1]] - ref_uv[self.F[:, 0]], ref_uv[self.F[:, 2]] - ref_uv[self.F[:, 0]]
        R = np.stack([e1, e2], axis=2)  # (k,2,2): columns are the reference edges
        area = 0.5 * np.abs(np.linalg.det(R))
        self.Rinv = np.linalg.inv(R)
        zs = z[self.F]
        cur = 0.5 * np.abs(np.linalg.det(np.stack([zs[:, 1] - zs[:, 0], zs[:, 2] - zs[:, 0]], axis=2)))
        # reference triangles at the current map's mean scale, so det J ~ 1 where the map is regular
        self.Rinv = self.Rinv * np.sqrt(area.sum() / max(cur.sum(), 1e-300))
        self.weight = area / area.sum()

    def jacobians(self, x):
        z = self.z.copy()
        z[self.free] = x.reshape(-1, 2)
        zs = z[self.F]
        E = np.stack([zs[:, 1] - zs[:, 0], zs[:, 2] - zs[:, 0]], axis=2)
        return E @ self.Rinv

    def min_det(self, x) -> float:
        return float(np.linalg.det(self.jacobians(x)).min())

    def __call__(self, x, eps):
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # a line search's wild trial steps
            value, grad = self._evaluate(x, eps)
        return (value, grad) if np.isfinite(value) else (np.inf, np.zeros_like(grad))

    def _evaluate(self, x, eps):
        J = self.jacobians(x)
        D = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        root = np.sqrt(eps * eps + D * D)
        # (D + root) / 2 without the cancellation where D << 0: eps^2 / (2 (root - D))
        chi = np.where(D >= 0, 0.5 * (D + root), eps * eps / (2.0 * (root - D)))
        tr = np.einsum("kij,kij->k", J, J)
        value = float(np.sum(self.weight * tr / chi))
        cof = np.stack([np.stack([J[:, 1, 1], -J[:, 1, 0]], 1), np.stack([-J[:, 0, 1], J[:, 0, 0]], 1)], 1)
        dchi = 0.5 * (1.0 + D / root)
        dJ = self.weight[:, None, None] * (2.0 * J / chi[:, None, None] - (tr * dchi / chi ** 2)[:, None, None] * cof)
        dE = dJ @ np.transpose(self.Rinv, (0, 2, 1))
        g = np.zeros_like(self.z)
        np.add.at(g, self.F[:, 1], dE[:, :, 0])
        np.add.at(g, self.F[:, 2], dE[:, :, 1])
        np.add.at(g, self.F[:, 0], -dE[:, :, 0] - dE[:, :, 1])
        return value, g[self.free].ravel()


def _untangle_hole(z, F, ref_uv, idx, faces, outer_iterations: int = 40) -> np.ndarray | None:
    """The hole's vertices ``idx`` placed so that every triangle of ``faces`` is positive, or None."""
    from scipy.optimize import minimize

    energy = _FoldEnergy(z, F, ref_uv, faces, idx)
    x = z[idx].ravel().copy()
    mindet = energy.min_det(x)
    eps = np.sqrt(1e-6 + 0.04 * min(mindet, 0.0) ** 2)
    previous = energy(x, eps)[0]
    for _ in range(outer_iterations):
        x = minimize(energy, x, args=(eps,), jac=True, method="L-BFGS-B", options={"maxiter": 100}).x
        mindet = energy.min_det(x)
        if mindet > 0:
            return x.reshape(-1, 2)
        value = energy(x, eps)[0]
        sigma = max(1.0 - value / previous, 0.1)
        mu = (1.0 - sigma) * 0.5 * (mindet + np.sqrt(eps * eps + mindet * mindet))
        # Garanzha's update, but at least 30 % smaller each round: his alone can take 50 rounds on a fold
        # of ~100 vertices, a cost that buys nothing here (the repair only has to be positive)
        eps = min(2.0 * np.sqrt(mu * (mu - mindet)) if mindet < mu else 1e-10, 0.7 * eps)
        previous = energy(x, eps)[0]
    return None


def untangle(z: np.ndarray, F: np.ndarray, reference_uv: np.ndarray, *, max_rings: int = 4,
             fixed: np.ndarray | None = None) -> tuple[np.ndarray, UntangleReport]:
    """``z (n,2)``, the map of a disk's vertices into the plane, with its flipped triangles repaired.

    ``reference_uv (n,2)`` is a flip-free layout of the same disk (A's cut-slim layout): the shape a
    repaired hole takes after. ``fixed (n,) bool`` (default: the disk's boundary) never moves.
    Each fold (flipped triangles sharing vertices) is repaired on its own: its free vertices, grown by
    1, 2, ... ``max_rings`` rings of free neighbours, are moved to untangle the triangles they touch
    (:class:`_FoldEnergy`) with everything else held, and the first hole that comes out with all its
    triangles positive is kept; a fold no hole repairs stays as h left it.
    Returns the repaired copy and an :class:`UntangleReport`.
    """
    z = np.asarray(z, np.float64)
    ref = np.asarray(reference_uv, np.float64)
    n = len(z)
    free = ~(boundary_vertices(F, n) if fixed is None else np.asarray(fixed, bool))
    vertex_faces = sp.csr_matrix((np.ones(F.size), (F.ravel(), np.repeat(np.arange(len(F)), 3))), shape=(n, len(F)))
    adjacency = (vertex_faces @ vertex_faces.T).tocsr()
    flipped = np.flatnonzero(signed_areas(z, F) <= 0)
    out, widest = z.copy(), 0
    for fold in _folds(vertex_faces, flipped):
        if (signed_areas(out, F[flipped[fold]]) > 0).all():
            continue  # a neighbouring fold's repair repaired this one too
        hole = np.zeros(n, bool)
        hole[F[flipped[fold]].ravel()] = True
        for rings in range(1, max_rings + 1):
            hole = ((adjacency @ hole.astype(np.float64)) > 0)
            idx = np.flatnonzero(hole & free)
            if len(idx) == 0:
                break
            touched = np.flatnonzero(np.asarray(vertex_faces[idx].sum(axis=0)).ravel() > 0)
            placed = _untangle_hole(out, F, ref, idx, touched)
            if placed is not None:
                out[idx] = placed
                widest = max(widest, rings)
                break
    moved = np.any(out != z, axis=1)
    report = UntangleReport(flipped_before=len(flipped), moved=int(moved.sum()), rings=int(widest),
                            max_displacement=float(np.linalg.norm(out - z, axis=1).max()) if moved.any() else 0.0)
    return out, report
