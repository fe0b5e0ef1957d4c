"""Cut a genus-0 mesh through three cones into a disk and lay its boundary on the square.

The layout is the Euclidean sphere orbifold of the paper (cone angles pi/2, pi/2, pi)::

      a=(-1,1) ---- top ----- b=(1,1)         cone0 -> a, cone1 -> c,
        |                       |             centre -> b and b' (two copies)
       left                   right           top  <-> left   : rotation by -90 deg about a
        |                       |             bottom <-> right : rotation by -90 deg about c
      b'=(-1,-1) -- bottom -- c=(1,-1)

The cut is the union of two shortest edge paths, centre -> cone0 (top/left) and centre ->
cone1 (bottom/right); with a :class:`CutGuide` the edges near given points (where the other shape's
cut paths are believed to map) are cheaper, so the paths run there. Each cut-path vertex has one copy on each side of its path; both copies
are placed at the same arc-length parameter *of the path*, so the rotation maps one copy onto
the other exactly (that is what makes the parameterisation seamless).

Conventions: face ``i`` of the cut mesh is face ``i`` of the input (match face ids stay
valid) and cut vertex ``v < n`` is a copy of input vertex ``v`` (the extra copies are appended
after the ``n`` input vertices); ``vertex_origin`` maps every cut vertex to its input vertex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

from nssm.errors import NssmError

CORNER_A = np.array([-1.0, 1.0])  # cone0
CORNER_B = np.array([1.0, 1.0])  # centre, first copy
CORNER_C = np.array([1.0, -1.0])  # cone1
CORNER_B2 = np.array([-1.0, -1.0])  # centre, second copy
TWIN_ANGLE = -np.pi / 2  # rotation taking the top (bottom) copy onto the left (right) copy
TWIN_TOLERANCE = 1e-9


class CutError(NssmError):
    """The mesh cannot be cut through the given cones into a disk."""


@dataclass(frozen=True)
class CutGuide:
    """Points near which each cut path should run: an edge whose midpoint has its ``neighbours``-th
    nearest guide point at distance ``d`` costs ``length * (floor + (1 - floor) * min(1, d / radius)^2)``.

    Why: the two shapes of a pair are cut independently, each along its own shortest paths, and on
    some pairs the distillation stalls on that pair of layouts (FAUST tr_reg_007 -> tr_reg_008:
    Acc 0.29, match loss 3x the other pairs'). The images of A's cut paths,
    read off the fuzzy matches (:func:`matched_cut_guide`), pull B's cut onto the part of B that A's
    cut crosses (there: 0.086; bench/results/cut_guide_faust_r.md). The ``neighbours``-th distance,
    not the nearest, so that a few stray matches do not open a cheap corridor.

    Attributes:
        points0, points1: ``(k,3) float64`` guide points of the path centre -> cone0 and centre -> cone1.
        radius: distance (mesh units) within which edges get cheaper.
        floor: cost factor of an edge right at the guide points (0 < floor <= 1).
        neighbours: which nearest guide point sets the distance.
    """

    points0: np.ndarray
    points1: np.ndarray
    radius: float
    floor: float = 0.05
    neighbours: int = 5

    def factors(self, path: int, midpoints: np.ndarray) -> np.ndarray:
        """The cost factor of each edge (by its midpoint) for cut path ``path`` (0 or 1)."""
        from scipy.spatial import cKDTree

        points = np.asarray(self.points0 if path == 0 else self.points1, dtype=np.float64)
        if len(points) == 0:
            return np.ones(len(midpoints))
        k = min(self.neighbours, len(points))
        d, _ = cKDTree(points).query(midpoints, k=k)
        d = d if d.ndim == 1 else d[:, -1]
        return self.floor + (1.0 - self.floor) * np.minimum(1.0, d / self.radius) ** 2


@dataclass(frozen=True)
class SquareCut:
    """A mesh cut into a disk, with its boundary fixed on the square [-1,1]^2.

    Attributes:
        V: ``(n_cut,3) float64`` cut-mesh vertices (copies of input vertices).
        F: ``(m,3) int64`` cut-mesh faces, same order (and winding) as the input faces.
        vertex_origin: ``(n_cut,) int64`` input vertex of each cut vertex (identity on ``:n``).
        n_input_vertices: ``n``.
        boundary: ``(nb,) int64`` cut-vertex ids of the boundary loop, counter-clockwise in
            the layout (the faces' winding), starting at the centre copy at b'=(-1,-1).
        boundary_uv: ``(nb,2) float64`` square positions of ``boundary``.
        corners: ``(4,) int64`` cut-vertex ids at a, b, c, b' (cone0, centre, cone1, centre).
        cones: ``(3,) int64`` input vertex ids of the cones as given; ``centre`` indexes it.
        path0, path1: ``(k,) int64`` input vertex ids of the cut paths centre -> cone0 and
            centre -> cone1.
        twins: ``(t,2) int64`` boundary cut-vertex pairs ``(p, q)`` that are copies of one
            input vertex: ``uv[q] = R(twin_angle) (uv[p] - twin_pivot) + twin_pivot``; ``p``
            lies on top/bottom, ``q`` on left/right; the pair (b, b') is included (pivot a).
        twin_pivot: ``(t,2) float64`` rotation centre (corner a or c).
        twin_angle: ``(t,) float64`` rotation angle in radians (always -pi/2 here).
    """

    V: np.ndarray
    F: np.ndarray
    vertex_origin: np.ndarray
    n_input_vertices: int
    boundary: np.ndarray
    boundary_uv: np.ndarray
    corners: np.ndarray
    cones: np.ndarray
    centre: int
    path0: np.ndarray
    path1: np.ndarray
    twins: np.ndarray
    twin_pivot: np.ndarray
    twin_angle: np.ndarray


def rotate_about(uv: np.ndarray, pivot: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate points ``uv (t,2)`` about ``pivot (t,2)`` by ``angle (t,)`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    d = uv - pivot
    return pivot + np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=1)


def twin_residual(uv: np.ndarray, cut: SquareCut) -> float:
    """Largest distance between a twin's copy and the rotated other copy (0 when seamless)."""
    if len(cut.twins) == 0:
        return 0.0
    mapped = rotate_about(uv[cut.twins[:, 0]], cut.twin_pivot, cut.twin_angle)
    return float(np.abs(mapped - uv[cut.twins[:, 1]]).max())


def opposite_halfedges(F: np.ndarray, n_vertices: int) -> np.ndarray:
    """Opposite of every half-edge, ``(3m,) int64`` (``-1`` on the boundary).

    Half-edge ``3f+k`` runs ``F[f,k] -> F[f,(k+1)%3]``. Raises :class:`CutError` when a
    directed edge occurs twice (non-manifold edge or inconsistent orientation).
    """
    src = F.ravel().astype(np.int64)
    dst = F[:, [1, 2, 0]].ravel().astype(np.int64)
    key, rkey = src * n_vertices + dst, dst * n_vertices + src
    order = np.argsort(key, kind="stable")
    sk = key[order]
    if np.any(sk[1:] == sk[:-1]):
        raise CutError("a directed edge occurs in two faces: the mesh is non-manifold or inconsistently oriented")
    pos = np.minimum(np.searchsorted(sk, rkey), len(sk) - 1)
    return np.where(sk[pos] == rkey, order[pos], -1)


def _check_closed_genus0(V, F, opp):
    if np.any(opp < 0):
        raise CutError(f"the mesh has {int((opp < 0).sum())} boundary edges; cutting needs a closed surface")
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    if not used.all():
        raise CutError(f"{int((~used).sum())} vertices are not referenced by any face; remove them first")
    n_comp, _ = connected_components(_edge_graph(V, F), directed=False)
    chi = len(V) - len(F) * 3 // 2 + len(F)  # closed: E = 3F/2
    if n_comp != 1 or chi != 2:
        raise CutError(
            f"the mesh must be one closed genus-0 surface (got {n_comp} components, Euler characteristic {chi})"
        )


def _edge_graph(V, F, excluded=None, guide: CutGuide | None = None, path: int = 0) -> sp.csr_matrix:
    """Symmetric sparse matrix of edge lengths (times ``guide``'s factors for cut path ``path``); edges
    touching ``excluded`` vertices dropped."""
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e = e[e[:, 0] < e[:, 1]]  # each interior edge once (closed mesh: both directions occur)
    if excluded is not None:
        e = e[~(excluded[e[:, 0]] | excluded[e[:, 1]])]
    w = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    if guide is not None:
        w = w * guide.factors(path, 0.5 * (V[e[:, 0]] + V[e[:, 1]]))
    w = np.maximum(w, 1e-300)  # csgraph treats explicit zeros as missing edges
    n = len(V)
    g = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n))
    return (g + g.T).tocsr()


def _shortest_path(graph, source: int, target: int, what: str) -> np.ndarray:
    dist, pred = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    if not np.isfinite(dist[target]):
        raise CutError(f"no edge path for {what}")
    path = [target]
    while path[-1] != source:
        path.append(int(pred[path[-1]]))
    return np.array(path[::-1], dtype=np.int64)


def cut_paths(V, F, cones, centre: int, guide: CutGuide | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two shortest edge paths from the centre cone: to cone0, then to cone1 avoiding the first
    (shortest under ``guide``'s edge costs where one is given).

    The first path also avoids cone1, so the second can always end there; the second path
    may touch the first only at the centre, which makes their union a tree (the cut of a
    sphere along a tree is a disk).
    """
    others = [int(cones[i]) for i in range(3) if i != centre]
    c, k0, k1 = int(cones[centre]), others[0], others[1]
    n = len(V)
    excl = np.zeros(n, dtype=bool)
    excl[k1] = True
    path0 = _shortest_path(_edge_graph(V, F, excl, guide, 0), c, k0, f"centre {c} -> cone0 {k0} avoiding cone1 {k1}")
    mesh_graph = _edge_graph(V, F) if guide is not None else None
    if guide is not None:
        path0 = without_chords(path0, mesh_graph)
    excl[:] = False
    excl[path0[1:]] = True
    path1 = _shortest_path(
        _edge_graph(V, F, excl, guide, 1), c, k1, f"centre {c} -> cone1 {k1} avoiding the first cut path ({len(path0)} vertices)"
    )
    if guide is not None:
        path1 = without_chords(path1, mesh_graph)
    return path0, path1


def without_chords(path: np.ndarray, graph: sp.csr_matrix) -> np.ndarray:
    """``path`` with every loop closed by a mesh edge cut out: from each vertex, straight on to the
    furthest later path vertex it shares an edge with.

    A path that runs beside itself (a guided path wanders in its cheap tube; a shortest path never
    does, by the triangle inequality) leaves triangles with all three corners on the cut, which land
    on one side of the square with zero area and break the Tutte start (4 of 12 guided FAUST cuts)."""
    where = {int(v): i for i, v in enumerate(path)}
    out, i = [int(path[0])], 0
    while i < len(path) - 1:
        later = [where[int(u)] for u in graph.indices[graph.indptr[path[i]]:graph.indptr[path[i] + 1]]
                 if where.get(int(u), -1) > i]
        i = max(later)
        out.append(int(path[i]))
    return np.array(out, dtype=np.int64)


def matched_cut_guide(VA, FA, cones_a, centre: int, matches: dict, VB, FB, *, select_radius: float,
                      tube_radius: float, floor: float = 0.05, neighbours: int = 5) -> CutGuide:
    """The :class:`CutGuide` for B's cut from A's and the matches A -> B (``src_face``/``src_bary`` on A,
    ``tgt_face``/``tgt_bary`` on B): A's cut paths (:func:`cut_paths` through A's cones, as cut-slim cuts
    A), and for each path the target points of the matches whose source lies within ``select_radius`` of
    it; B's edges get cheaper within ``tube_radius`` of those. Both radii are in units of sqrt(area) of
    their own shape."""
    from scipy.spatial import cKDTree

    from nssm.geometry.triangles import barycentric_interpolate, face_areas

    VA, VB = np.asarray(VA, np.float64), np.asarray(VB, np.float64)
    FA, FB = np.asarray(FA, np.int64), np.asarray(FB, np.int64)
    src = barycentric_interpolate(VA, FA, matches["src_face"], matches["src_bary"])
    tgt = barycentric_interpolate(VB, FB, matches["tgt_face"], matches["tgt_bary"])
    r_a = select_radius * np.sqrt(face_areas(VA, FA).sum())
    points = []
    for path in cut_paths(VA, FA, cones_a, centre):
        d = cKDTree(VA[path]).query(src)[0] if len(src) else np.zeros(0)
        points.append(tgt[d <= r_a])
    return CutGuide(points0=points[0], points1=points[1], radius=float(tube_radius * np.sqrt(face_areas(VB, FB).sum())),
                    floor=float(floor), neighbours=int(neighbours))


def cut_along(F: np.ndarray, n_vertices: int, cut_edges: np.ndarray, opp: np.ndarray):
    """Duplicate vertices along ``cut_edges (k,2)`` so that those edges become boundary.

    Corners (face, vertex) around a vertex stay glued across every edge that is not cut;
    each resulting group of corners is one cut vertex. Returns ``(F_cut (m,3) int64,
    vertex_origin (n_cut,) int64)``; the first copy of every vertex keeps its id.
    """
    m = len(F)
    n = n_vertices
    cut_keys = np.unique(np.sort(cut_edges, axis=1) @ np.array([n, 1]))
    h = np.arange(3 * m)
    src = F.ravel()
    dst = F[:, [1, 2, 0]].ravel()
    keys = np.minimum(src, dst) * n + np.maximum(src, dst)
    glue = (src < dst) & ~np.isin(keys, cut_keys) & (opp >= 0)
    h, o = h[glue], opp[glue]
    nxt = lambda x: 3 * (x // 3) + (x % 3 + 1) % 3  # noqa: E731  next half-edge in the face
    # half-edge h: src s -> dst d in face f, its opposite o: d -> s in face g.
    # corner of s: h in f and nxt(o) in g; corner of d: nxt(h) in f and o in g.
    a = np.concatenate([h, nxt(h)])
    b = np.concatenate([nxt(o), o])
    graph = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(3 * m, 3 * m))
    n_groups, label = connected_components(graph, directed=False)
    group_origin = np.empty(n_groups, dtype=np.int64)
    group_origin[label] = src
    # the first group of each vertex keeps the vertex id, further groups are appended
    order = np.argsort(group_origin, kind="stable")
    first = np.ones(n_groups, dtype=bool)
    first[order[1:]] = group_origin[order[1:]] != group_origin[order[:-1]]
    new_id = np.empty(n_groups, dtype=np.int64)
    new_id[first] = group_origin[first]
    extra = np.flatnonzero(~first)
    new_id[extra] = n + np.arange(len(extra))
    F_cut = new_id[label].reshape(m, 3)
    vertex_origin = np.concatenate([np.arange(n, dtype=np.int64), group_origin[extra]])
    return F_cut, vertex_origin


def oriented_boundary_loop(F: np.ndarray, n_vertices: int, opp: np.ndarray) -> np.ndarray:
    """The single boundary loop, following the faces' half-edge direction (interior on the left)."""
    bh = np.flatnonzero(opp < 0)
    src = F.ravel()[bh]
    dst = F[:, [1, 2, 0]].ravel()[bh]
    if len(np.unique(src)) != len(src):
        raise CutError("the cut mesh has a non-manifold boundary vertex")
    nxt = np.full(n_vertices, -1, dtype=np.int64)
    nxt[src] = dst
    loop = [int(src[0])]
    while True:
        v = int(nxt[loop[-1]])
        if v == loop[0]:
            break
        if v < 0 or len(loop) > len(src):
            raise CutError("the cut mesh boundary is not a closed loop")
        loop.append(v)
    if len(loop) != len(src):
        raise CutError(f"the cut mesh has several boundary loops ({len(src)} boundary edges, loop of {len(loop)})")
    return np.array(loop, dtype=np.int64)


def _arc_parameter(V, path) -> np.ndarray:
    """Arc length from the path's *end* (the cone), divided by the path length: 1 at the centre."""
    seg = np.linalg.norm(np.diff(V[path], axis=0), axis=1)
    from_start = np.concatenate([[0.0], np.cumsum(seg)])
    return (from_start[-1] - from_start) / from_start[-1]


def _layout_on_square(V, loop, origin, path0, path1):
    """Rotate the loop to start at b' and place it on the square by path arc length.

    Returns ``(loop, uv (nb,2), (i_a, i_b, i_c))`` with the loop positions of the corners.
    """
    c, k0, k1 = int(path0[0]), int(path0[-1]), int(path1[-1])
    lo = origin[loop]
    # start at the centre copy from which the (counter-clockwise) loop reaches cone1 first:
    # that copy is b'=(-1,-1), and the loop then runs b' -> c -> b -> a -> b'
    pos_k0, pos_k1 = int(np.flatnonzero(lo == k0)[0]), int(np.flatnonzero(lo == k1)[0])
    start = next(int(p) for p in np.flatnonzero(lo == c) if (pos_k1 - p) % len(loop) < (pos_k0 - p) % len(loop))
    loop = np.roll(loop, -start)
    lo = origin[loop]
    i_c, i_a = int(np.flatnonzero(lo == k1)[0]), int(np.flatnonzero(lo == k0)[0])
    i_b = int(np.flatnonzero(lo == c)[1])
    sides = {
        "bottom": (slice(0, i_c + 1), path1),
        "right": (slice(i_c, i_b + 1), path1[::-1]),
        "top": (slice(i_b, i_a + 1), path0),
        "left": (slice(i_a, len(loop)), path0[::-1][:-1]),  # the closing b' is loop[0]
    }
    for name, (sl, expect) in sides.items():
        if not np.array_equal(lo[sl], expect):
            raise CutError(f"internal: the {name} side of the cut boundary does not follow its cut path")

    u1, u0 = _arc_parameter(V, path1), _arc_parameter(V, path0)  # 1 at the centre, 0 at the cone
    uv = np.empty((len(loop), 2))
    uv[0 : i_c + 1] = np.stack([1 - 2 * u1, -np.ones_like(u1)], 1)  # bottom: b' -> c
    uv[i_c : i_b + 1] = np.stack([np.ones_like(u1), -1 + 2 * u1], 1)[::-1]  # right: c -> b
    uv[i_b : i_a + 1] = np.stack([-1 + 2 * u0, np.ones_like(u0)], 1)  # top: b -> a
    uv[i_a:] = np.stack([-np.ones_like(u0), 1 - 2 * u0], 1)[::-1][:-1]  # left: a -> (b')
    uv[[i_a, i_b, i_c, 0]] = np.stack([CORNER_A, CORNER_B, CORNER_C, CORNER_B2])  # exact corners
    return loop, uv, (i_a, i_b, i_c)


def _twin_table(loop, i_a, i_b, i_c):
    """Pairs (top|bottom copy, left|right copy) of every interior path vertex, plus (b, b')."""
    bottom = loop[1:i_c]  # interior of path1, in path order
    right = loop[i_c + 1 : i_b][::-1]
    top = loop[i_b + 1 : i_a]  # interior of path0, in path order
    left = loop[i_a + 1 :][::-1]
    twins = np.concatenate([np.stack([bottom, right], 1), np.stack([top, left], 1), [[loop[i_b], loop[0]]]])
    pivot = np.concatenate([np.tile(CORNER_C, (len(bottom), 1)), np.tile(CORNER_A, (len(top) + 1, 1))])
    return twins.astype(np.int64), pivot, np.full(len(twins), TWIN_ANGLE)


def cut_to_square(V: np.ndarray, F: np.ndarray, cones, centre: int, guide: CutGuide | None = None) -> SquareCut:
    """Cut a closed genus-0 mesh through three cones and fix its boundary on the square.

    Args:
        V: ``(n,3) float64``; F: ``(m,3) int64``, closed, consistently oriented, genus 0.
        cones: ``(3,) int64`` cone vertex ids; ``centre`` indexes the centre cone in it. The
            other two, in index order, are cone0 (corner a) and cone1 (corner c). Use the
            same cones order and centre on both shapes of a pair.
        guide: where the cut paths should run (:class:`CutGuide`); None: plain shortest paths.
    Raises:
        CutError: not a closed genus-0 surface, coinciding cones, or no disjoint cut paths.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    cones = np.asarray(cones, dtype=np.int64).ravel()
    if len(cones) != 3 or centre not in (0, 1, 2):
        raise CutError(f"need 3 cones and a centre index in 0..2 (got {len(cones)} cones, centre {centre})")
    if len(np.unique(cones)) != 3:
        raise CutError(f"the cones coincide: {cones.tolist()}")
    if cones.min() < 0 or cones.max() >= len(V):
        raise CutError(f"cone vertex ids {cones.tolist()} out of range for {len(V)} vertices")
    n = len(V)
    opp = opposite_halfedges(F, n)
    _check_closed_genus0(V, F, opp)

    path0, path1 = cut_paths(V, F, cones, centre, guide)
    cut_edges = np.concatenate(
        [np.stack([path0[:-1], path0[1:]], 1), np.stack([path1[:-1], path1[1:]], 1)]
    )
    F_cut, origin = cut_along(F, n, cut_edges, opp)
    n_cut = len(origin)
    # cutting a sphere along a tree: every path vertex but the two leaves (cones) doubles
    expected = len(path0) + len(path1) - 3
    if n_cut - n != expected:
        raise CutError(f"cutting produced {n_cut - n} extra vertices, expected {expected} (is the mesh manifold?)")
    loop = oriented_boundary_loop(F_cut, n_cut, opposite_halfedges(F_cut, n_cut))
    if len(loop) != 2 * expected + 2:  # 2 copies of interior path vertices and centre, 2 leaves
        raise CutError(f"the cut boundary has {len(loop)} vertices, expected {2 * expected + 2}")

    loop, uv, (i_a, i_b, i_c) = _layout_on_square(V, loop, origin, path0, path1)
    corners = loop[[i_a, i_b, i_c, 0]]
    twins, pivot, angle = _twin_table(loop, i_a, i_b, i_c)

    result = SquareCut(
        V=V[origin],
        F=F_cut,
        vertex_origin=origin,
        n_input_vertices=n,
        boundary=loop,
        boundary_uv=uv,
        corners=corners.astype(np.int64),
        cones=cones,
        centre=int(centre),
        path0=path0,
        path1=path1,
        twins=twins,
        twin_pivot=pivot,
        twin_angle=angle,
    )
    full_uv = np.zeros((n_cut, 2))
    full_uv[loop] = uv
    residual = twin_residual(full_uv, result)
    if residual > TWIN_TOLERANCE:
        raise CutError(f"internal: boundary twins inconsistent by {residual:.3g}")
    return result
