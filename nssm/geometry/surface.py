"""Piecewise-linear surfaces over a 2D triangulation: point location and f(uv) -> xyz.

:class:`TriangleLocator` finds, for query points, the triangle of a *given* 2D triangulation
that contains them (a uniform-grid bucket of triangle bounding boxes, then exact barycentric
tests on the candidates; the most-inside candidate wins). It works for any triangle soup,
also with flipped or overlapping triangles (as produced by pushing a mesh through a map).

:class:`PLSurface` is the piecewise-linear inverse parameterisation ``f: [-1,1]^2 -> R^3``
of a cut mesh (the "pl" surface, replacing the neural surface f_B): locate the face, then
``f(q) = A_f q + t_f`` with the face's affine map, so ``f`` is differentiable in ``q`` with
the face Jacobian ``A_f`` as gradient. Queries outside the square are clamped into it.
"""

from __future__ import annotations

import numpy as np

from nssm.geometry.triangles import barycentric_interpolate, clip_barycentrics

INSIDE_TOLERANCE = 1e-9


def _smallest(bary: np.ndarray) -> np.ndarray:
    """``bary.min(axis=1)`` of ``(k,3)``, NaN kept (the strided reduction took as long as the rest of locate)."""
    return np.minimum(np.minimum(bary[:, 0], bary[:, 1]), bary[:, 2])


def _first_per_query(qi: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Index of the first ``mask`` candidate of each query that has one (``qi`` grouped by query)."""
    idx = np.flatnonzero(mask)
    keep = np.ones(len(idx), dtype=bool)
    keep[1:] = qi[idx[1:]] != qi[idx[:-1]]
    return idx[keep]


class TriangleLocator:
    """Point location in a fixed 2D triangle set (solver pattern: build once, query often).

    Args:
        uv: ``(n,2) float64`` vertex positions; faces: ``(m,3) int64``.
        cells_per_triangle: grid resolution, about this many grid cells per triangle.
    """

    def __init__(self, uv: np.ndarray, faces: np.ndarray, cells_per_triangle: float = 1.0):
        self.uv = np.asarray(uv, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        tri = self.uv[self.faces]  # (m,3,2)
        self.lo = tri.min(axis=1).min(axis=0)
        hi = tri.max(axis=1).max(axis=0)
        span = np.maximum(hi - self.lo, 1e-12)
        g = int(np.clip(np.sqrt(cells_per_triangle * len(self.faces)), 1, 2048))
        self.shape = np.array([g, g])
        self.cell = span / self.shape
        c0 = self._cell_of(tri.min(axis=1))
        c1 = self._cell_of(tri.max(axis=1))
        nx, ny = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
        counts = nx * ny
        face = np.repeat(np.arange(len(self.faces)), counts)
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        cx = c0[face, 0] + local % nx[face]
        cy = c0[face, 1] + local // nx[face]
        key = cx * g + cy
        order = np.argsort(key, kind="stable")  # stable: faces in id order within a cell
        self.cell_faces = face[order]
        self.cell_start = np.searchsorted(key[order], np.arange(g * g + 1))
        # per-face terms of the barycentric coordinates, computed once instead of for every candidate
        self._corner = tri[:, 0]
        self._e1, self._e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        self._den = self._e1[:, 0] * self._e2[:, 1] - self._e2[:, 0] * self._e1[:, 1]

    def _cell_of(self, p: np.ndarray) -> np.ndarray:
        c = np.floor((p - self.lo) / self.cell).astype(np.int64)
        return np.clip(c, 0, self.shape - 1)

    def candidates(self, q: np.ndarray):
        """``(query_index (k,), face (k,), bary (k,3))`` for every candidate pair, faces in id order."""
        c = self._cell_of(q)
        key = c[:, 0] * self.shape[1] + c[:, 1]
        start, stop = self.cell_start[key], self.cell_start[key + 1]
        counts = stop - start
        qi = np.repeat(np.arange(len(q)), counts)
        pos = np.repeat(start - (np.cumsum(counts) - counts), counts) + np.arange(counts.sum())
        face = self.cell_faces[pos]
        v0, v1, v2, den = self._e1[face], self._e2[face], q[qi] - self._corner[face], self._den[face]
        with np.errstate(divide="ignore", invalid="ignore"):  # a degenerate face: non-finite, so a miss
            l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
            l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
            return qi, face, np.stack([1.0 - l1 - l2, l1, l2], axis=1)

    def locate(self, q: np.ndarray):
        """Containing face of each query point ``q (N,2)``.

        Returns ``(face (N,) int64, bary (N,3) float64, min_bary (N,) float64)``: among the
        candidates the first face (lowest id) with all barycentrics >= -1e-9 wins, else the
        most-inside one (largest smallest barycentric; ``min_bary < 0`` flags a miss);
        ``face = -1`` only when no candidate triangle exists at all.
        """
        q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        qi, face, bary = self.candidates(q)
        score = np.nan_to_num(_smallest(bary), nan=-np.inf)
        inside = score >= -INSIDE_TOLERANCE
        best_face = np.full(len(q), -1, dtype=np.int64)
        best_bary = np.full((len(q), 3), np.nan)
        best_score = np.full(len(q), -np.inf)
        if len(qi):
            # candidates() lists each query's candidates together, faces in id order, so the first inside
            # candidate of a query is its lowest-id containing face; a query with none takes its first
            # candidate of largest score. (A lexsort of all candidates said the same at twice the cost.)
            sel = _first_per_query(qi, inside)
            first = np.flatnonzero(np.diff(np.r_[-1, qi]))  # each query's first candidate
            if len(sel) < len(first):  # some query lies in no candidate
                missed = np.ones(len(q), dtype=bool)
                missed[qi[sel]] = False
                seg_max = np.maximum.reduceat(score, first)
                top = (score == np.repeat(seg_max, np.diff(np.r_[first, len(qi)]))) & missed[qi]
                sel = np.concatenate([sel, _first_per_query(qi, top)])
            best_face[qi[sel]] = face[sel]
            best_bary[qi[sel]] = bary[sel]
            best_score[qi[sel]] = score[sel]
        return best_face, best_bary, best_score

    def hit_counts(self, q: np.ndarray, strict: float = 1e-6) -> np.ndarray:
        """Number of distinct triangles strictly containing each point (min bary > ``strict``)."""
        q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        qi, _, bary = self.candidates(q)
        hit = np.nan_to_num(_smallest(bary), nan=-np.inf) > strict
        return np.bincount(qi[hit], minlength=len(q))


class PLSurface:
    """The piecewise-linear map ``uv -> xyz`` of a cut mesh laid out on [-1,1]^2.

    Args:
        uv: ``(n_cut,2) float64`` layout covering the square (flip-free).
        faces: ``(m,3) int64``; xyz: ``(n_cut,3) float64`` 3D positions of the cut vertices.
    """

    def __init__(self, uv: np.ndarray, faces: np.ndarray, xyz: np.ndarray):
        self.uv = np.asarray(uv, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.xyz = np.asarray(xyz, dtype=np.float64)
        self.locator = TriangleLocator(self.uv, self.faces)
        # per-face affine map xyz = A q + t from the UV triangle to the 3D triangle
        tri_uv, tri_xyz = self.uv[self.faces], self.xyz[self.faces]
        E = np.stack([tri_uv[:, 1] - tri_uv[:, 0], tri_uv[:, 2] - tri_uv[:, 0]], axis=2)  # (m,2,2)
        D = np.stack([tri_xyz[:, 1] - tri_xyz[:, 0], tri_xyz[:, 2] - tri_xyz[:, 0]], axis=2)  # (m,3,2)
        self.jacobian = D @ np.linalg.inv(E)  # (m,3,2)
        self.offset = tri_xyz[:, 0] - np.einsum("mij,mj->mi", self.jacobian, tri_uv[:, 0])
        self._torch = {}

    def locate(self, q: np.ndarray):
        """``(face (N,) int64, bary (N,3) float64)`` of ``q (N,2)`` after clamping into the square;
        barycentrics are clipped to >= 0 and renormalised."""
        q = np.clip(np.asarray(q, dtype=np.float64).reshape(-1, 2), -1.0, 1.0)
        face, bary, _ = self.locator.locate(q)
        bary = clip_barycentrics(np.nan_to_num(bary), floor=1e-300)
        return face, bary

    def evaluate(self, q: np.ndarray) -> np.ndarray:
        """``(N,3) float64`` surface points of ``q (N,2)`` (numpy, no gradient)."""
        face, bary = self.locate(q)
        return barycentric_interpolate(self.xyz, self.faces, face, bary)

    def _tensors(self, dtype, device):
        key = (dtype, device)
        if key not in self._torch:
            import torch

            self._torch[key] = (
                torch.as_tensor(self.jacobian, dtype=dtype, device=device),
                torch.as_tensor(self.offset, dtype=dtype, device=device),
            )
        return self._torch[key]

    def __call__(self, q):
        """``q (N,2)`` torch tensor -> ``(N,3)`` surface points, differentiable in ``q``.

        The face lookup carries no gradient; inside a face the map is affine, so the
        gradient is the face Jacobian. Points outside the square are clamped into it first
        (the clamp passes no gradient in the clamped direction).
        """
        import torch

        qc = q.clamp(-1.0, 1.0)
        # the face alone, as locate() finds it (qc is in the square already; its clipped barycentrics are not needed)
        face, _, _ = self.locator.locate(qc.detach().cpu().numpy().astype(np.float64))
        J, t = self._tensors(q.dtype, q.device)
        f = torch.as_tensor(face, device=q.device)
        return torch.einsum("nij,nj->ni", J[f], qc) + t[f]
