"""Combinatorial and geometric checks of triangle meshes (pure numpy/scipy).

All functions take ``V (n,3) float64`` and ``F (m,3) int64`` and never modify them.
:func:`mesh_report` gathers everything intake needs to accept, repair or refuse a mesh.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from nssm.geometry.triangles import face_areas


def surface_area(V, F) -> float:
    return float(face_areas(V, F).sum())


def signed_volume(V, F) -> float:
    """Signed enclosed volume; positive for a closed mesh with outward-facing normals."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def undirected_edges(F: np.ndarray):
    """Unique undirected edges ``(e,2) int64`` and the number of faces using each ``(e,) int64``."""
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    sorted_edges = np.sort(directed, axis=1)
    edges, counts = np.unique(sorted_edges, axis=0, return_counts=True)
    return edges, counts


def vertex_components(n_vertices: int, F: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the vertices referenced by faces; unreferenced vertices get -1."""
    rows = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    cols = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    adj = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(adj, directed=False)
    used = np.zeros(n_vertices, dtype=bool)
    used[F.ravel()] = True
    labels = labels.astype(np.int64)
    labels[~used] = -1
    # renumber so components are 0..k-1 over referenced vertices only
    uniq, labels_used = np.unique(labels[used], return_inverse=True)
    labels[used] = labels_used
    return len(uniq), labels


def degenerate_faces(V, F, area_tolerance: float) -> np.ndarray:
    """Boolean mask of faces with a repeated vertex or area below ``area_tolerance``."""
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    return repeated | (face_areas(V, F) <= area_tolerance)


def duplicate_faces(F) -> np.ndarray:
    """Boolean mask marking every face after the first that uses the same three vertices
    (in any order or orientation)."""
    key = np.sort(F, axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    mask = np.ones(len(F), dtype=bool)
    mask[first] = False
    return mask


def non_manifold_vertices(n_vertices: int, F: np.ndarray) -> np.ndarray:
    """Ids of vertices whose incident faces do not form one edge-connected fan.

    Computed by counting, per vertex, the connected components of its incident faces
    linked through shared edges that contain the vertex.
    """
    m = len(F)
    # incidences (vertex, the two other vertices of the face)
    vert = F.ravel()
    other1 = F[:, [1, 2, 0]].ravel()
    other2 = F[:, [2, 0, 1]].ravel()
    # each incidence touches two "spoke" edges (vert, other1) and (vert, other2); incidences
    # of the same vertex sharing a spoke are in the same fan.
    inc = np.arange(3 * m)
    spokes = np.concatenate([np.stack([vert, other1], 1), np.stack([vert, other2], 1)])
    inc2 = np.concatenate([inc, inc])
    order = np.lexsort((spokes[:, 1], spokes[:, 0]))
    s = spokes[order]
    same = np.all(s[1:] == s[:-1], axis=1)
    a = inc2[order][:-1][same]
    b = inc2[order][1:][same]
    graph = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(3 * m, 3 * m))
    _, labels = connected_components(graph, directed=False)
    fans_per_vertex = np.zeros(n_vertices, dtype=np.int64)
    uniq = np.unique(np.stack([vert, labels], 1), axis=0)
    np.add.at(fans_per_vertex, uniq[:, 0], 1)
    return np.flatnonzero(fans_per_vertex > 1)


def boundary_vertices(F: np.ndarray, n_vertices: int) -> np.ndarray:
    """``(n,) bool``: the vertices on an edge that only one face uses (a cut mesh's boundary)."""
    edges, counts = undirected_edges(F)
    on = np.zeros(n_vertices, bool)
    on[edges[counts == 1].ravel()] = True
    return on


def boundary_loops(F: np.ndarray) -> list[np.ndarray]:
    """Boundary loops (vertex id arrays) of an edge-manifold mesh, largest first."""
    edges, counts = undirected_edges(F)
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    bset = {tuple(e) for e in edges[counts == 1]}
    nxt = {}
    for a, b in directed:
        if (min(a, b), max(a, b)) in bset:
            nxt.setdefault(int(a), []).append(int(b))
    loops, seen = [], set()
    for start in list(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen and v in nxt:
            seen.add(v)
            loop.append(v)
            v = nxt[v][0]
        loops.append(np.array(loop, dtype=np.int64))
    loops.sort(key=len, reverse=True)
    return loops


def inconsistent_orientation_edges(F: np.ndarray) -> int:
    """Number of directed edges used twice in the same direction (orientation conflicts)."""
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    _, counts = np.unique(directed, axis=0, return_counts=True)
    return int((counts > 1).sum())


def mesh_report(V: np.ndarray, F: np.ndarray, area_tolerance: float = 0.0) -> dict:
    """Everything intake checks, as plain JSON-able numbers.

    ``genus`` is computed from the Euler characteristic per component only when the mesh
    is an edge-manifold, and is ``None`` otherwise (it is not defined).
    """
    n = len(V)
    finite = np.isfinite(V).all(axis=1)
    edges, counts = undirected_edges(F)
    n_components, labels = vertex_components(n, F)
    used = labels >= 0
    n_boundary_edges = int((counts == 1).sum())
    n_nonmanifold_edges = int((counts > 2).sum())
    report = {
        "n_vertices": int(n),
        "n_faces": int(len(F)),
        "n_edges": int(len(edges)),
        "n_nonfinite_vertices": int((~finite).sum()),
        "n_unreferenced_vertices": int((~used).sum()),
        "n_components": int(n_components),
        "n_boundary_edges": n_boundary_edges,
        "n_nonmanifold_edges": n_nonmanifold_edges,
        "n_degenerate_faces": int(degenerate_faces(V, F, area_tolerance).sum()) if finite.all() else None,
        "n_duplicate_faces": int(duplicate_faces(F).sum()),
        "n_orientation_conflicts": inconsistent_orientation_edges(F),
    }
    report["n_nonmanifold_vertices"] = int(len(non_manifold_vertices(n, F))) if n_nonmanifold_edges == 0 else None
    chi = int(used.sum()) - len(edges) + len(F)
    report["euler_characteristic"] = chi
    if n_nonmanifold_edges == 0:
        n_loops = len(boundary_loops(F)) if n_boundary_edges else 0
        report["n_boundary_loops"] = n_loops
        # chi = sum over components of (2 - 2g - b)
        report["genus"] = int((2 * n_components - n_loops - chi) // 2)
    else:
        report["n_boundary_loops"] = None
        report["genus"] = None
    return report
