"""Cone selection: the K=3 most reliable, well separated fuzzy-match pairs.

The paper ("Cones" paragraph) aggregates all fuzzy matches into a sparse face x face count
matrix ``M``, extracts a bipartite matching, ranks the matched pairs by ``M_ij`` and keeps
the best pairs that are far apart (mean geodesic distance over the two shapes >= tau).

Choices made here (and why):

* **Matching in both directions.** Hopcroft-Karp (``scipy``'s ``maximum_bipartite_matching``)
  is unweighted and returns *a* maximum matching, which depends on which side it starts
  from. Running it on ``M`` and on ``M.T`` and keeping only the pairs both agree on removes
  pairs that are merely an artefact of the traversal order (upstream does the same).
* **Geodesics between representative vertices.** Each matched face is represented by its
  vertex nearest to the face centroid; that vertex is also the cone handed to the cut, so
  the separation we test is the separation the cut will see. Distances come from the heat
  method (potpourri3d, robust intrinsic Laplacian): one factorisation per shape and ~ms per
  source, ~0.4 % from exact geodesics, which is plenty for a threshold test; exact MMP
  (``igl.exact_geodesic``) costs ~0.5 s per source on 10k faces.
* **Normalisation by sqrt(area)**, not area (upstream's), so tau is scale-free.
* Heat distances are not exactly symmetric; separations are measured from the cone accepted
  first, as in the greedy test.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import maximum_bipartite_matching

from nssm.errors import ConfigError, NssmError
from nssm.geometry.geodesics import GeodesicSolver
from nssm.geometry.topology import surface_area

log = logging.getLogger(__name__)


class ConeSelectionError(NssmError):
    """No set of well separated, distinct cones can be extracted from the fuzzy matches."""


@dataclass(frozen=True)
class Cones:
    """The selected cones; index k of every array is the same cone on both shapes.

    Attributes:
        vertices_a, vertices_b: ``(K,) int64`` cone vertex ids on A and on B (the vertex of
            the matched face nearest to its centroid).
        faces_a, faces_b: ``(K,) int64`` the matched faces the cones come from.
        counts: ``(K,) int64`` ``M_ij`` of each selected face pair (number of fuzzy matches).
        separation: ``(K,K) float64`` mean over the two shapes of the geodesic distance
            between cones, each divided by sqrt(area) of its shape; symmetric, zero diagonal;
            every off-diagonal entry is >= tau.
        separation_a, separation_b: ``(K,K) float64`` the same per shape.
        tau: the separation threshold finally used (lowered from the requested one when
            needed; see ``tau_requested``).
        tau_requested: the threshold asked for.
        centre: index (into the K cones) of the cone nearest to the others
            (argmin over cones of the max separation to the others): the centre of the cut.
        n_candidates: number of face pairs on which both matchings agreed (landmarks not counted).
        selection: how the candidates were ranked (``select_cones``' layout_check and landmark_pairs).
        landmarks: the landmark each cone is, where they are landmarks.
    """

    vertices_a: np.ndarray
    vertices_b: np.ndarray
    faces_a: np.ndarray
    faces_b: np.ndarray
    counts: np.ndarray
    separation: np.ndarray
    separation_a: np.ndarray
    separation_b: np.ndarray
    tau: float
    tau_requested: float
    centre: int
    n_candidates: int
    # count, eccentric where the count-ranked cones failed the layout check, landmarks or landmarks+count
    selection: str = "count"
    landmarks: tuple = ()  # the index into select_cones' landmark_pairs of each cone that is a landmark

    @property
    def tau_lowered(self) -> bool:
        return self.tau < self.tau_requested

    def min_separation(self) -> float:
        k = len(self.vertices_a)
        return float(self.separation[~np.eye(k, dtype=bool)].min())


def representative_vertices(V: np.ndarray, F: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """For each face id in ``faces`` ``(k,) int64``: its vertex nearest to the face centroid."""
    tri = V[F[faces]]  # (k,3,3)
    centroid = tri.mean(axis=1, keepdims=True)
    nearest = np.argmin(np.linalg.norm(tri - centroid, axis=2), axis=1)
    return F[faces, nearest].astype(np.int64)


def candidate_pairs(src_face, tgt_face, n_faces_a: int, n_faces_b: int):
    """Face pairs both bipartite matchings agree on, best first.

    Args:
        src_face, tgt_face: ``(k,) int64`` face ids of the fuzzy matches on A and B.
    Returns:
        ``(faces_a, faces_b, counts)``, each ``(c,) int64``, sorted by decreasing count
        (ties: by face id on A, for determinism).
    """
    src_face = np.asarray(src_face, dtype=np.int64)
    tgt_face = np.asarray(tgt_face, dtype=np.int64)
    # duplicate (i,j) entries are summed by the COO->CSR conversion: that is M_ij
    M = sp.coo_matrix(
        (np.ones(len(src_face), dtype=np.int64), (src_face, tgt_face)), shape=(n_faces_a, n_faces_b)
    ).tocsr()
    M.sum_duplicates()
    col_of_row = maximum_bipartite_matching(M, perm_type="column")  # A face -> B face
    row_of_col = maximum_bipartite_matching(M.T.tocsr(), perm_type="column")  # B face -> A face
    rows = np.flatnonzero(col_of_row >= 0)
    cols = col_of_row[rows]
    agree = row_of_col[cols] == rows
    fa, fb = rows[agree].astype(np.int64), cols[agree].astype(np.int64)
    counts = np.asarray(M[fa, fb]).ravel().astype(np.int64)
    order = np.lexsort((fa, -counts))
    return fa[order], fb[order], counts[order]


class _Geodesics:
    """Heat-method distances from a few source vertices, normalised by sqrt(area), cached."""

    def __init__(self, V, F):
        # t_coef 1.0 (potpourri3d's default), unlike the evaluation metrics' 0.5 (nssm.evaluation.metrics.T_COEF):
        # kept so cone selection stays bit-identical; unifying them changes which cones are chosen (left for later).
        self._solver = GeodesicSolver(V, F, t_coef=1.0)
        self._norm = 1.0 / np.sqrt(surface_area(V, F))
        self._cache: dict[int, np.ndarray] = {}

    def from_vertex(self, v: int) -> np.ndarray:
        v = int(v)
        if v not in self._cache:
            self._cache[v] = self._solver.field(v) * self._norm
        return self._cache[v]


def _validate(VA, FA, VB, FB, src_face, tgt_face, n_cones, tau, tau_step, tau_min):
    if len(src_face) != len(tgt_face):
        raise ConeSelectionError(f"src_face has {len(src_face)} entries but tgt_face has {len(tgt_face)}")
    for name, faces, F in (("src_face", src_face, FA), ("tgt_face", tgt_face, FB)):
        if len(faces) and (faces.min() < 0 or faces.max() >= len(F)):
            raise ConeSelectionError(
                f"{name} holds face ids {faces.min()}..{faces.max()} but the mesh has {len(F)} faces"
            )
    if n_cones < 2:
        raise ConfigError(f"n_cones must be >= 2, got {n_cones}")
    if not (tau > 0 and tau_min > 0 and tau_step > 0 and tau_min <= tau):
        raise ConfigError(
            f"need 0 < tau_min <= tau and tau_step > 0 (got tau={tau}, tau_step={tau_step}, tau_min={tau_min}); "
            "a zero threshold would accept coinciding cones"
        )


def _greedy(fa, fb, va, vb, geo_a, geo_b, tau, n_cones):
    """Accept candidates in rank order when separated by >= tau from every accepted cone.

    Returns ``(accepted indices, best separation any rejected candidate reached,
    number rejected because they share a cone vertex with an accepted one)``.
    """
    accepted: list[int] = []
    best_rejected = 0.0
    n_coincident = 0
    for k in range(len(fa)):
        if not accepted:
            accepted.append(k)
            continue
        # a shared vertex means the same cone twice, whatever the (noisy) distance says
        if any(va[k] == va[j] or vb[k] == vb[j] for j in accepted):
            n_coincident += 1
            continue
        sep = min(0.5 * (geo_a.from_vertex(va[j])[va[k]] + geo_b.from_vertex(vb[j])[vb[k]]) for j in accepted)
        if sep >= tau:
            accepted.append(k)
            if len(accepted) == n_cones:
                break
        else:
            best_rejected = max(best_rejected, sep)
    return accepted, best_rejected, n_coincident


def eccentricity(geo: "_Geodesics", V: np.ndarray, n_sources: int = 10) -> np.ndarray:
    """Per-vertex mean normalised geodesic distance to ``n_sources`` farthest-point samples: large at the tips of
    protrusions (a hand, the end of a glasses' temple), small in the middle of the body."""
    from nssm.matching.matches import farthest_point_samples

    return np.mean([geo.from_vertex(int(v)) for v in farthest_point_samples(V, n_sources)], axis=0)


def select_cones(
    VA: np.ndarray,
    FA: np.ndarray,
    VB: np.ndarray,
    FB: np.ndarray,
    src_face: np.ndarray,
    tgt_face: np.ndarray,
    n_cones: int = 3,
    tau: float = 0.3,
    tau_step: float = 0.05,
    tau_min: float = 0.05,
    layout_check=None,
    landmark_pairs=None,
    landmark_tau_min: float | None = None,
    landmark_fill: bool = False,
    landmark_tau: float | None = None,
) -> Cones:
    """Select ``n_cones`` corresponding cones on A and B from fuzzy matches.

    Args:
        VA, FA, VB, FB: the two meshes, ``(n,3) float64`` / ``(m,3) int64``.
        src_face, tgt_face: ``(k,) int64`` matched face on A and on B for each fuzzy match
            (the barycentric coordinates are not needed: matches are aggregated per face).
        tau: required mean normalised geodesic separation between any two cones; when fewer
            than ``n_cones`` separated candidates exist it is lowered by ``tau_step`` down to
            ``tau_min`` and the final value is recorded in the result.
        layout_check: ``f(vertices_a, vertices_b, centre) -> None or a reason``: whether the cut through
            the cones can be laid out (:func:`nssm.param.square.layout_check`). Where the cones ranked by
            match count fail it, the candidates are ranked by A's :func:`eccentricity` instead (the tips of
            protrusions first: a cut through them leaves no long protrusion for the Tutte start to crush)
            and that set is kept if it passes; ``selection`` records which.
        landmark_pairs: ``(faces_a, faces_b, confidence)``, each ``(L,)``: body landmarks found on both shapes
            (``nssm.views.pose``), tried before the fuzzy matches. Ranked by confidence (the lower of the two
            shapes'), accepted greedily at ``tau`` (lowered by ``tau_step`` down to ``landmark_tau_min`` where no
            three are that far apart; never lowered without it) and kept if they pass ``layout_check``
            (``selection`` then starts with ``landmarks``); else the matches' candidates are used as without them.
            Why: on TOSCA's gorilla -> human pairs the landmarks lie 0.01-0.16 sqrt(area) from their ground-truth
            images, the best-counted match faces 0.03-0.41 (2-4 matches a face pair), and distill-map pins
            the cones onto each other.
        landmark_tau: where three or more landmarks are found, the separation they are first tried at (default
            ``tau``), lowered by ``tau_step`` down to ``landmark_tau_min``. Why: taken greedily by confidence at 0.3,
            FAUST tr_reg_011 -> tr_reg_013 got ankle, knee and heel, all on the legs, and its final map 0.0233
            sqrt(area) off (ZoomOut's vertex map 0.0117); at 0.5 the elbow replaces the heel: 0.0184.
        landmark_fill: with fewer than ``n_cones`` landmark pairs, they are still the first cones and the matches'
            best-counted candidates fill the rest (the same greedy at ``tau`` down to ``tau_min``; ``selection``
            ``landmarks+count``), where they pass ``layout_check``. Why: TOSCA's gorilla_04 sits with its hands on
            its head, so its wrists touch another part and only its ankles remain; three match cones put the maps
            of gorilla_04 -> man_04 and -> woman_05 0.243 and 0.226 sqrt(area) off, the ankles and one match cone
            0.131 and 0.157.
    Raises:
        ConeSelectionError: fewer than ``n_cones`` candidate pairs, or no separated set even
            at ``tau_min`` (the message gives the candidate count and best separation).
        ConfigError: invalid thresholds.
    """
    src_face = np.asarray(src_face, dtype=np.int64).ravel()
    tgt_face = np.asarray(tgt_face, dtype=np.int64).ravel()
    _validate(VA, FA, VB, FB, src_face, tgt_face, n_cones, tau, tau_step, tau_min)
    if landmark_tau is not None and not landmark_tau >= tau_min:
        raise ConfigError(f"cone_selection.landmark_tau = {landmark_tau} must be >= tau_min = {tau_min}")

    fa, fb, counts = candidate_pairs(src_face, tgt_face, len(FA), len(FB))
    if len(fa) < n_cones:
        raise ConeSelectionError(
            f"only {len(fa)} candidate face pair(s) from {len(src_face)} fuzzy matches "
            f"(on {len(np.unique(src_face))} face(s) of A and {len(np.unique(tgt_face))} of B); "
            f"{n_cones} cones need at least {n_cones} distinct matched face pairs"
        )
    n_landmarks, by_confidence = 0, np.zeros(0, np.int64)
    if landmark_pairs is not None and len(landmark_pairs[0]) >= (1 if landmark_fill else n_cones):
        lm_a, lm_b, lm_confidence = (np.asarray(x).ravel() for x in landmark_pairs)
        lm_a, lm_b = lm_a.astype(np.int64), lm_b.astype(np.int64)
        lm_counts = np.array([np.count_nonzero((src_face == i) & (tgt_face == j)) for i, j in zip(lm_a, lm_b)],
                             np.int64)
        n_landmarks = len(lm_a)
        by_confidence = np.lexsort((np.arange(n_landmarks), -lm_confidence))
        fa, fb, counts = np.r_[lm_a, fa], np.r_[lm_b, fb], np.r_[lm_counts, counts]
    va = representative_vertices(VA, FA, fa)
    vb = representative_vertices(VB, FB, fb)
    geo_a, geo_b = _Geodesics(VA, FA), _Geodesics(VB, FB)
    from_matches = n_landmarks + np.arange(len(fa) - n_landmarks)

    thresholds = _thresholds(tau, tau_step, tau_min)

    def separated(order, thresholds=thresholds):
        """The greedy set over the candidates in ``order``, at the highest threshold that gives one."""
        for t in thresholds:
            accepted, best_rejected, n_coincident = _greedy(fa[order], fb[order], va[order], vb[order], geo_a, geo_b,
                                                            t, n_cones)
            if len(accepted) == n_cones:
                return order[np.asarray(accepted, dtype=np.int64)], t
        coincide = (
            f"; {n_coincident} candidate(s) coincide with an accepted cone (same vertex)" if n_coincident else ""
        )
        raise ConeSelectionError(
            f"cannot find {n_cones} cones separated by >= {thresholds[-1]:.3g}: {len(order)} candidate pairs, "
            f"greedy accepted {len(accepted)}, best separation reached by a rejected candidate "
            f"{best_rejected:.4f} (normalised geodesic){coincide}"
        )

    def centred(idx):
        sel_a, sel_b = va[idx], vb[idx]
        # separation of cones i < j measured from the earlier-accepted one as source: exactly the
        # number the greedy test compared with tau (heat distances are only nearly symmetric)
        sep_a, sep_b = np.zeros((n_cones, n_cones)), np.zeros((n_cones, n_cones))
        for i in range(n_cones):
            for j in range(i + 1, n_cones):
                sep_a[i, j] = sep_a[j, i] = geo_a.from_vertex(sel_a[i])[sel_a[j]]
                sep_b[i, j] = sep_b[j, i] = geo_b.from_vertex(sel_b[i])[sel_b[j]]
        sep = 0.5 * (sep_a + sep_b)
        return sel_a, sel_b, sep_a, sep_b, sep, int(np.argmin(sep.max(axis=1)))

    found = None
    lm_tau = tau if landmark_tau is None else float(landmark_tau)
    if n_landmarks >= n_cones:
        floor = lm_tau if landmark_tau_min is None else landmark_tau_min
        found = _laid_out(separated, centred, layout_check, by_confidence, "landmarks",
                          thresholds=[x for x in _thresholds(lm_tau, tau_step, tau_min) if x >= floor - 1e-12]
                          or [lm_tau])
    elif n_landmarks:
        found = _laid_out(separated, centred, layout_check, np.r_[by_confidence, from_matches],
                          "landmarks+count")
    if found is not None:
        idx, t, chosen, selection = found
        requested = lm_tau if selection == "landmarks" else tau
        return _cones(chosen, idx, fa, fb, counts, t, requested, len(fa) - n_landmarks, selection,
                      landmarks=tuple(int(i) for i in idx if i < n_landmarks))
    idx, t = separated(from_matches)
    sel_a, sel_b, sep_a, sep_b, sep, centre = centred(idx)
    selection = "count"
    if layout_check is not None:
        reason = layout_check(sel_a, sel_b, centre)
        if reason:
            log.warning("the cones ranked by match count cannot be laid out (%s): ranking by eccentricity on A", reason)
            ecc = eccentricity(geo_a, VA)[va]
            e_idx, e_t = separated(from_matches[np.lexsort((-counts[from_matches], -ecc[from_matches]))])
            e_sel = centred(e_idx)
            e_reason = layout_check(e_sel[0], e_sel[1], e_sel[5])
            if e_reason:
                log.warning("the eccentric cones cannot be laid out either (%s): keeping the ranked ones", e_reason)
                selection = f"count (layout check failed: {reason}; eccentric cones too: {e_reason})"
            else:
                idx, t = e_idx, e_t
                sel_a, sel_b, sep_a, sep_b, sep, centre = e_sel
                selection = f"eccentric (the count-ranked cones failed the layout check: {reason})"
    if t < tau:
        log.warning("cone separation threshold lowered from %.3f to %.3f", tau, t)
    return _cones((sel_a, sel_b, sep_a, sep_b, sep, centre), idx, fa, fb, counts, t, tau, len(fa) - n_landmarks,
                  selection)


def _thresholds(start: float, step: float, stop: float) -> list:
    """The separation thresholds tried: start, start - step, ..., down to stop (inclusive, up to rounding)."""
    n_steps = int(np.floor((start - stop) / step + 1e-9))
    out = [start - i * step for i in range(n_steps + 1)]
    if out[-1] > stop + 1e-12:
        out.append(stop)
    return out


def _laid_out(separated, centred, layout_check, order, selection, thresholds=None):
    """``(idx, tau, centred cones, selection)`` of the greedy over the candidates in ``order`` (the landmarks, or
    the landmarks then the matches' candidates), or None where no separated set exists or it fails
    ``layout_check`` (logged: the cones then all come from the fuzzy matches)."""
    try:
        idx, t = separated(order) if thresholds is None else separated(order, thresholds=thresholds)
    except ConeSelectionError as why:
        log.info("%s cones: %s; taking the cones from the fuzzy matches", selection, why)
        return None
    chosen = centred(idx)
    reason = layout_check(chosen[0], chosen[1], chosen[5]) if layout_check else None
    if reason:
        log.warning("the %s cones cannot be laid out (%s): taking the cones from the fuzzy matches", selection, reason)
        return None
    return idx, t, chosen, selection


def _cones(chosen, idx, fa, fb, counts, t, tau, n_candidates, selection, landmarks=()) -> Cones:
    sel_a, sel_b, sep_a, sep_b, sep, centre = chosen
    # defensive: distinct faces are guaranteed by the matching, distinct vertices by _greedy
    if len(np.unique(sel_a)) < len(idx) or len(np.unique(sel_b)) < len(idx):
        raise ConeSelectionError(f"selected cones coincide: vertices on A {sel_a}, on B {sel_b}")

    def frozen(a):
        a = np.ascontiguousarray(a)
        a.setflags(write=False)
        return a

    return Cones(
        vertices_a=frozen(sel_a),
        vertices_b=frozen(sel_b),
        faces_a=frozen(fa[idx]),
        faces_b=frozen(fb[idx]),
        counts=frozen(counts[idx]),
        separation=frozen(sep),
        separation_a=frozen(sep_a),
        separation_b=frozen(sep_b),
        tau=float(t),
        tau_requested=float(tau),
        centre=centre,
        n_candidates=int(n_candidates),
        selection=selection,
        landmarks=landmarks,
    )
