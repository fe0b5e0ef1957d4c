"""Geodesic distances on a triangle mesh: one solver, built once per mesh and queried many times.

:class:`GeodesicSolver` wraps potpourri3d's ``MeshHeatMethodDistanceSolver`` (heat method on the
robust intrinsic Laplacian: one factorisation per mesh, ~ms per source vertex) or libigl's exact MMP
geodesics (``igl.exact_geodesic``, ~0.35-0.5 s per source on 10k faces: for landmark sets and tests).
Cone selection (:mod:`nssm.param.cones`) and the evaluation metrics (:mod:`nssm.evaluation.metrics`)
both use it, with different heat time steps (``t_coef``; see their call sites).
"""

from __future__ import annotations

import numpy as np

from nssm.geometry.topology import vertex_components
from nssm.geometry.triangles import barycentric_interpolate, check_surface_points


class GeodesicSolver:
    """Geodesic distances on one mesh between surface points and vertices (potpourri3d solver pattern).

    Build once per mesh, query many times. ``method="heat"`` uses potpourri3d's
    ``MeshHeatMethodDistanceSolver`` (robust intrinsic Laplacian; 1.6 ms per source vertex on a 5k-vertex
    mesh, a few percent from exact); ``method="exact"`` uses libigl's exact MMP geodesics (~0.35 s per
    source on 10k faces: for landmark sets and tests).

    ``t_coef`` scales the heat method's time step ``t = t_coef * h²`` (potpourri3d's default is 1.0).
    Measured against exact geodesics, 0.5 lowers the median relative error from 2.8 % (1.0) to 1.8 %
    on faust_r, from 1.5 % to 1.0 % on tosca_noniso and from 1-1.8 % to 0.7 % on SHREC'07 meshes;
    0.25 is worse again on all but faust_r (too little smoothing for irregular meshes). The default
    0.5 is the evaluation's; cone selection passes 1.0.

    On meshes with several connected components, points and sources on different components have no
    geodesic; their distance is the Euclidean one, as in the SHREC'19 evaluation script.
    """

    def __init__(self, V: np.ndarray, F: np.ndarray, method: str = "heat", t_coef: float = 0.5):
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        self.method = method
        if method == "heat":
            import potpourri3d as pp3d  # lazy: heavy native module

            self._heat = pp3d.MeshHeatMethodDistanceSolver(self.V, self.F, t_coef=t_coef)
        elif method != "exact":
            raise ValueError(f"unknown geodesic method {method!r}; use 'heat' or 'exact'")
        self.n_components, self._component = vertex_components(len(self.V), self.F)

    def field(self, vertex: int) -> np.ndarray:
        """Geodesic distance ``(n,) float64`` from vertex ``vertex`` to every vertex of the mesh."""
        if self.method == "heat":
            return np.asarray(self._heat.compute_distance(int(vertex)), dtype=np.float64)
        import igl

        empty = np.zeros(0, dtype=np.int64)
        all_vertices = np.arange(len(self.V), dtype=np.int64)
        return np.asarray(
            igl.exact_geodesic(self.V, self.F, np.array([vertex], dtype=np.int64), empty, all_vertices, empty),
            dtype=np.float64,
        )

    def point_to_vertex(self, face: np.ndarray, bary: np.ndarray, vertex: np.ndarray) -> np.ndarray:
        """Distances ``(k,) float64`` between surface points ``(face[r], bary[r])`` and vertices
        ``vertex[r]`` (``face (k,) int64``, ``bary (k,3) float64``, ``vertex (k,) int64``).

        Rows are grouped by vertex so each unique vertex costs one distance-field solve. A point in a
        face incident to its vertex needs none: the geodesic there is the straight segment (exact), which
        keeps near-bijective maps cheap (most A -> B -> A images stay in the one-ring).
        """
        face, bary = check_surface_points((face, bary), len(np.asarray(face)), len(self.F), "points")
        vertex = np.asarray(vertex, dtype=np.int64)
        if vertex.shape != face.shape:
            raise ValueError(f"vertex {vertex.shape} and face {face.shape} must have the same length")
        if vertex.size and (vertex.min() < 0 or vertex.max() >= len(self.V)):
            raise ValueError(f"vertex ids span {vertex.min()}..{vertex.max()}, mesh has {len(self.V)} vertices")
        corners = self.F[face]  # (k,3)
        out = np.empty(len(vertex))
        local = (corners == vertex[:, None]).any(axis=1)
        if local.any():
            xyz = barycentric_interpolate(self.V, self.F, face[local], bary[local])
            out[local] = np.linalg.norm(xyz - self.V[vertex[local]], axis=1)
        far = np.flatnonzero(~local)
        uniq, inverse = np.unique(vertex[far], return_inverse=True)
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(len(uniq) + 1))
        for g, source in enumerate(uniq):
            rows = far[order[bounds[g] : bounds[g + 1]]]
            dist = self.field(source)
            out[rows] = np.einsum("kj,kj->k", bary[rows], dist[corners[rows]])
        if self.n_components > 1:
            other = self._component[corners[:, 0]] != self._component[vertex]
            if other.any():
                xyz = barycentric_interpolate(self.V, self.F, face[other], bary[other])
                out[other] = np.linalg.norm(xyz - self.V[vertex[other]], axis=1)
        return out
