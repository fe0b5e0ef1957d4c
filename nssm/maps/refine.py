"""Spectral refinement of a dense map (the refine-map stage's algorithm).

Our distilled map is seamless, bijective and correctly oriented (it never swaps left and right),
but its accuracy is bounded by the fuzzy matches it was distilled from. ZoomOut (Melzi et al.
2019) is accurate on near-isometric pairs but, started from descriptors alone, swaps left and
right on a third of the FAUST pairs. Started from *our* map it inherits our orientation:

1. our dense map A -> B (and B -> A) as a sparse pull-back matrix ``Pi (n_A, n_B)`` (barycentric
   rows);
2. a start for ZoomOut, one of two (``start``):

   * ``guided`` (the default): the functional map pyFM's README quick start fits (the ``zoomout``
     baseline's: WKS descriptors, Laplacian and descriptor commutativity, orientation term), with
     three descriptors more: B's coordinate functions paired with their pull-backs ``Pi X_B`` through
     our map. WKS alone is blind to left and right (a reflection preserves it); our map's image
     coordinates are not, and, projected on 30 eigenfunctions, their noise is filtered out. Then
     ZoomOut in the baseline's steps of 5, from 30 to ``k_final`` (100, the baseline's own end);
   * ``our_map``: the functional map read off our map, ``C = Phi_A^T M_A Pi Phi_B`` at ``k_init``
     eigenfunctions, then ZoomOut to ``k_final`` in steps of ``step``. It stays closer to our map and
     inherits its errors: on FAUST tr_reg_004 -> tr_reg_009 (our map 0.159) it reached 0.127 where
     ``guided`` reached 0.031 (bench/results/refine_start_faust_r.md);
3. a per-pair check that needs no ground truth (:func:`accept_refinement`): the refined map must
   not reverse orientation (the 3D inversion test of :func:`nssm.evaluation.metrics.inversions`) nor move far
   from our map (mean displacement, on B, in sqrt(area) units). Where it fails, our map is kept.

The refined vertex correspondences then become the matches of a second distillation
(:mod:`nssm.stages.refine_map`), so the final map is again seamless and bijective. Before it, B's
cones move to where the refined map puts A's (:func:`transferred_cones`) and B is laid out again: the
distillation pins each cone of A onto a cone of B, and cones chosen from the fuzzy matches sit 0.02-0.36
sqrt(area) away from the true images on FAUST, which pulled the whole distilled map off.

pyFM (``pyfmaps``) does the Laplace-Beltrami bases and the ZoomOut iterations; it is the library
the baseline uses too, so both sides of the comparison share one implementation.
"""

from __future__ import annotations

import copy
import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from nssm.evaluation.metrics import inversions, vertex_map_to_dense
from nssm.geometry.triangles import barycentric_interpolate, face_areas

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RefineParams:
    """``start``: ``guided`` or ``our_map`` (module docstring); ``guide_weight``: scale of the guiding
    descriptors against WKS's (each column has unit L2 norm before it); ``landmark_weight``: the same for the
    body landmarks' proximity fields (``guided`` only; where the pair shares landmarks); ``k_init``: eigenfunctions of the functional map read off our map (``our_map`` only); ``k_final``: after
    ZoomOut (both starts; ``step`` per iteration with ``our_map``, the preset's 5 with ``guided``); ``max_inv_increase``: largest allowed rise of the 3D inversion fraction
    over our map's; ``max_displacement``: largest allowed mean distance (sqrt(area) of B) between a
    vertex's image under our map and under the refined one; ``area_normalize``: both shapes scaled to unit
    area before the spectral part, as pyFM's documentation loads meshes (``TriMesh(..., area_normalize=True)``).
    Eigenfunctions are normalised by their own shape's mass matrix, so a source of 2.7 times its target's
    area (TOSCA 8_gorilla_02 -> 8_man_06) has smaller spectral coordinates, and ZoomOut's nearest-neighbour
    map collapsed onto a few hundred of the target's vertices (Acc 0.52; 0.11 on unit areas)."""

    start: str = "guided"
    guide_weight: float = 1.0
    landmark_weight: float = 0.0
    k_init: int = 20
    k_final: int = 100
    step: int = 4
    max_inv_increase: float = 0.25
    max_displacement: float = 0.25
    area_normalize: bool = True

    def __post_init__(self):
        if self.start not in STARTS:
            raise ValueError(f"refine_map.start must be one of {', '.join(STARTS)}, not {self.start!r}")


STARTS = ("guided", "our_map")


def pullback_matrix(face: np.ndarray, bary: np.ndarray, F_target: np.ndarray, n_target: int) -> sp.csr_matrix:
    """``(n_src, n_target)`` sparse: row i holds the barycentric weights of vertex i's image."""
    face = np.asarray(face, np.int64)
    rows = np.repeat(np.arange(len(face)), 3)
    cols = np.asarray(F_target, np.int64)[face].ravel()
    return sp.csr_matrix((np.asarray(bary, np.float64).ravel(), (rows, cols)), shape=(len(face), n_target))


def spectral_mesh(V: np.ndarray, F: np.ndarray, k: int):
    """A pyFM ``TriMesh`` with ``k`` Laplace-Beltrami eigenpairs (cotangent Laplacian, lumped mass)."""
    from pyFM.mesh import TriMesh

    mesh = TriMesh(np.asarray(V, np.float64), np.asarray(F, np.int64))
    mesh.process(k=k, intrinsic=False, verbose=False)
    return mesh


def zoomout_from_map(mesh_src, mesh_tgt, pullback: sp.csr_matrix, params: RefineParams) -> np.ndarray:
    """ZoomOut started from a dense map src -> tgt (``pullback (n_src, n_tgt)``); returns the refined
    vertex map ``(n_src,) int64`` (ids on the target)."""
    from pyFM.refine.zoomout import zoomout_refine

    k0 = params.k_init
    phi_s, phi_t = mesh_src.eigenvectors, mesh_tgt.eigenvectors
    # pyFM's FM_12 maps functions of mesh1 (here: the target) to mesh2 (the source).
    fm = phi_s[:, :k0].T @ (mesh_src.A @ (pullback @ phi_t[:, :k0]))
    nit = max(0, (params.k_final - k0) // params.step)
    _, p2p = zoomout_refine(fm, phi_t, phi_s, nit=nit, step=params.step, A2=mesh_src.A, return_p2p=True,
                            verbose=False)
    return np.asarray(p2p, np.int64)


def guided_zoomout(V_src, F_src, V_tgt, F_tgt, pullback: sp.csr_matrix, params: RefineParams,
                   landmarks: tuple[np.ndarray, np.ndarray] | None = None, spectral: dict | None = None,
                   sides: tuple[str, str] = ("A", "B")) -> np.ndarray:
    """The ``guided`` start: pyFM's README fit with our map's image coordinates as extra descriptors, then
    its ZoomOut; returns the vertex map src -> tgt ``(n_src,) int64``.

    ``landmarks = (on src (n_src,c), on tgt (n_tgt,c))``: the body landmarks' proximity fields shared by the two
    shapes (vit-features' ``vertex_landmark`` columns), added as ``c`` descriptor pairs more, scaled by
    ``params.landmark_weight``: functions that correspond by meaning, not by isometry.

    ``spectral``: the pair's cache of pyFM meshes with their eigenpairs (see :func:`refine_dense_maps`), read and
    filled under ``sides`` = (the source's key, the target's)."""
    from pyFM.functional import FunctionalMapping
    from pyFM.mesh import TriMesh

    from nssm.baselines.zoomout import ZOOMOUT_PRESETS

    pre, fit, zoom, _ = ZOOMOUT_PRESETS["readme"]  # the shapes are scaled here (refine_map.area_normalize)
    # a small mesh has fewer eigenpairs than the preset asks for: fewer processed, fewer ZoomOut steps
    k_max = min(pre["k_process"], len(V_src) - 2, len(V_tgt) - 2)
    pre = dict(pre, k_process=k_max, k_descr=min(128, k_max))
    # ZoomOut from the fit's size to params.k_final in the preset's steps (30 -> 100 in 14 steps of 5 is the preset's own)
    zoom = dict(zoom, nit=max(0, (min(params.k_final, k_max) - fit["K"]) // zoom["step"]))
    # pyFM's point-to-point map goes from mesh2 to mesh1: the target is mesh1
    cached = {} if spectral is None else spectral
    src, tgt = (cached[side] if side in cached else TriMesh(np.asarray(V, np.float64), np.asarray(F, np.int64))
                for side, V, F in zip(sides, (V_src, V_tgt), (F_src, F_tgt)))
    fm = FunctionalMapping(tgt, src)  # it works on copies of the two meshes
    fm.preprocess(**pre, verbose=False)
    if spectral is not None:  # the copies now hold their eigenpairs: kept (copied, whatever the fit does to them)
        spectral[sides[0]], spectral[sides[1]] = copy.deepcopy(fm.mesh2), copy.deepcopy(fm.mesh1)
    coords = np.asarray(V_tgt, np.float64) - np.asarray(V_tgt, np.float64).mean(axis=0)
    fm.add_descriptors(coords, pullback @ coords)  # unit L2 norm per column, as WKS's
    fm.descr1[:, -3:] *= params.guide_weight
    fm.descr2[:, -3:] *= params.guide_weight
    if landmarks is not None and landmarks[0].shape[1] and params.landmark_weight > 0:
        c = landmarks[0].shape[1]
        fm.add_descriptors(np.asarray(landmarks[1], np.float64), np.asarray(landmarks[0], np.float64))
        fm.descr1[:, -c:] *= params.landmark_weight
        fm.descr2[:, -c:] *= params.landmark_weight
    fm.fit(**fit, verbose=False)
    refined = fm.zoomout_refine(**zoom, verbose=False)
    return np.asarray(fm.get_p2p(FM=refined), np.int64)


def mean_displacement(V_t, F_t, old_map, new_map) -> float:
    """Mean Euclidean distance between the images of every source vertex under two dense maps, in
    units of sqrt(area) of the target."""
    p_old = barycentric_interpolate(V_t, F_t, *old_map)
    p_new = barycentric_interpolate(V_t, F_t, *new_map)
    return float(np.linalg.norm(p_old - p_new, axis=1).mean() / np.sqrt(face_areas(V_t, F_t).sum()))


def accept_refinement(inv_old: float, inv_new: float, displacement: float, params: RefineParams) -> tuple[bool, str]:
    """The ground-truth-free check of one direction; ``(accepted, reason)``."""
    if inv_new > inv_old + params.max_inv_increase:
        return False, f"inversions rose from {inv_old:.3f} to {inv_new:.3f} (orientation reversed?)"
    if displacement > params.max_displacement:
        return False, f"moved {displacement:.3f} sqrt(area) from our map (more than {params.max_displacement})"
    return True, "accepted"


def refine_dense_maps(VA, FA, VB, FB, map_ab, map_ba, params: RefineParams = RefineParams(),
                      landmarks: tuple[np.ndarray, np.ndarray] | None = None, spectral: dict | None = None) -> dict:
    """Refine both directions of our map (see the module docstring).

    ``map_ab = (face (n_A,) int64, bary (n_A,3))`` on B's faces, ``map_ba`` on A's. Returns a dict:
    ``landmarks = (on A (n_A,c), on B (n_B,c))``: see :func:`guided_zoomout`. ``vertex_ab (n_A,) int64`` / ``vertex_ba (n_B,)``: the refined vertex maps (our map's nearest
    vertex where a direction was rejected); ``accepted_ab`` / ``accepted_ba`` bool and
    ``reason_ab`` / ``reason_ba``; ``inv_*_before/after``, ``displacement_*``, ``seconds``.

    ``spectral``: a dict the caller keeps for the pair (empty at first): the two shapes' pyFM meshes with their
    Laplace-Beltrami eigenpairs, computed once and reused by the other direction and by further rounds with the
    same shapes and ``params.area_normalize``. The eigenpairs are the same either way (eigsh starts from a
    generator seeded afresh at each call, :func:`nssm.baselines.zoomout.seeded_default_rng`), so only time changes.
    """
    from nssm.baselines.zoomout import seeded_default_rng

    t0 = time.perf_counter()
    VA, VB = np.asarray(VA, np.float64), np.asarray(VB, np.float64)
    FA, FB = np.asarray(FA, np.int64), np.asarray(FB, np.int64)
    if params.area_normalize:  # the checks below are in sqrt(area) units and scale-free, so only ZoomOut changes
        VA, VB = unit_area(VA, FA), unit_area(VB, FB)
    with seeded_default_rng(0):  # scipy's eigsh starts from an unseeded vector otherwise
        out = _refine_both(VA, FA, VB, FB, map_ab, map_ba, params, landmarks, {} if spectral is None else spectral)
    out["seconds"] = time.perf_counter() - t0
    return out


def unit_area(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``V`` scaled about the origin to total area 1."""
    return V / np.sqrt(face_areas(V, F).sum())


def _refine_both(VA, FA, VB, FB, map_ab, map_ba, params: RefineParams, landmarks=None, spectral=None) -> dict:
    if params.start == "our_map":
        k = max(params.k_final, params.k_init) + params.step
        mesh_a, mesh_b = spectral_mesh(VA, FA, k), spectral_mesh(VB, FB, k)
    out = {}
    land_ab = land_ba = None
    if landmarks is not None:
        land_ab, land_ba = (landmarks[0], landmarks[1]), (landmarks[1], landmarks[0])
    for tag, (Vs, Fs, Vt, Ft, dense, land) in {
        "ab": (VA, FA, VB, FB, map_ab, land_ab),
        "ba": (VB, FB, VA, FA, map_ba, land_ba),
    }.items():
        dense = (np.asarray(dense[0], np.int64), np.asarray(dense[1], np.float64))
        pull = pullback_matrix(*dense, Ft, len(Vt))
        if params.start == "our_map":
            ms, mt = (mesh_a, mesh_b) if tag == "ab" else (mesh_b, mesh_a)
            vmap = zoomout_from_map(ms, mt, pull, params)
        else:
            vmap = guided_zoomout(Vs, Fs, Vt, Ft, pull, params, land, spectral, ("A", "B") if tag == "ab" else ("B", "A"))
        refined = vertex_map_to_dense(vmap, len(Vt), Ft)
        inv_old = inversions(Fs, Vt, Ft, dense).inv
        inv_new = inversions(Fs, Vt, Ft, refined).inv
        disp = mean_displacement(Vt, Ft, dense, refined)
        ok, reason = accept_refinement(inv_old, inv_new, disp, params)
        if not ok:
            vmap = nearest_vertex(Vt, Ft, dense)
        log.info("refine %s: inv %.4f -> %.4f, displacement %.4f: %s", tag, inv_old, inv_new, disp, reason)
        out.update({f"vertex_{tag}": vmap, f"accepted_{tag}": ok, f"reason_{tag}": reason,
                    f"inv_{tag}_before": inv_old, f"inv_{tag}_after": inv_new, f"displacement_{tag}": disp})
    return out


def nearest_vertex(V_t, F_t, dense) -> np.ndarray:
    """``(n,) int64``: the corner with the largest barycentric weight of each mapped point."""
    face, bary = dense
    return np.asarray(F_t, np.int64)[np.asarray(face, np.int64), np.argmax(bary, axis=1)]


def vertex_matches(vertex_ab: np.ndarray, vertex_ba: np.ndarray, FA: np.ndarray, FB: np.ndarray,
                   use_ab: bool = True, use_ba: bool = True, keep: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """Matches (src on A, tgt on B, as face + one-hot barycentric) from vertex maps A -> B and B -> A; with
    ``keep = (on A (n_A,) bool, on B (n_B,) bool)`` only the source vertices of each direction it marks
    (:func:`round_trip_keep`)."""
    nA, nB = len(vertex_ab), len(vertex_ba)
    keep_a, keep_b = keep if keep is not None else (np.ones(nA, bool), np.ones(nB, bool))
    src, tgt = [], []
    if use_ab:
        src.append(np.flatnonzero(keep_a)), tgt.append(np.asarray(vertex_ab, np.int64)[keep_a])
    if use_ba:
        src.append(np.asarray(vertex_ba, np.int64)[keep_b]), tgt.append(np.flatnonzero(keep_b))
    src, tgt = np.concatenate(src), np.concatenate(tgt)
    sf, sb = vertex_map_to_dense(src, nA, FA)
    tf, tb = vertex_map_to_dense(tgt, nB, FB)
    return {"src_face": sf, "src_bary": sb, "tgt_face": tf, "tgt_bary": tb}


def round_trip_errors(V_s: np.ndarray, F_s: np.ndarray, vertex_st: np.ndarray, vertex_ts: np.ndarray) -> np.ndarray:
    """``(n_s,)``: how far each source vertex lands from itself after the vertex maps there and back
    (``vertex_ts[vertex_st[i]]``), 3D, in sqrt(area) of the source."""
    V_s = np.asarray(V_s, np.float64)
    back = np.asarray(vertex_ts, np.int64)[np.asarray(vertex_st, np.int64)]
    return np.linalg.norm(V_s[back] - V_s, axis=1) / np.sqrt(face_areas(V_s, F_s).sum())


def round_trip_keep(VA, FA, VB, FB, vertex_ab, vertex_ba, max_round_trip: float) -> tuple[np.ndarray, np.ndarray]:
    """``(on A (n_A,) bool, on B (n_B,) bool)``: the refined correspondences whose round trip through the other
    direction's vertex map returns within ``max_round_trip`` sqrt(area) of where it began (all where 0). Where
    ZoomOut collapses a patch of one shape onto a few vertices of the other, only one vertex of the patch comes
    back to itself, so its many-to-one matches drop out and h interpolates there instead."""
    if max_round_trip <= 0:
        return np.ones(len(vertex_ab), bool), np.ones(len(vertex_ba), bool)
    return (round_trip_errors(VA, FA, vertex_ab, vertex_ba) <= max_round_trip,
            round_trip_errors(VB, FB, vertex_ba, vertex_ab) <= max_round_trip)


def transferred_cones(cones_a, VA, vertex_ab, vertex_ba, use_ab: bool) -> np.ndarray:
    """The vertices of B where the refined map puts A's cones: ``vertex_ab[cones_a]`` when the A -> B
    direction was accepted, else the vertex of B whose B -> A image lies nearest each cone (in 3D).
    ``(3,) int64``; it may repeat a vertex when the map folds (the caller checks)."""
    cones_a = np.asarray(cones_a, np.int64)
    if use_ab:
        return np.asarray(vertex_ab, np.int64)[cones_a]
    images = np.asarray(VA, np.float64)[np.asarray(vertex_ba, np.int64)]  # (n_B, 3)
    return np.array([int(np.argmin(np.linalg.norm(images - VA[c], axis=1))) for c in cones_a], np.int64)


def guarded_cones(moved, current, V_b, F_b, max_move: float) -> tuple[np.ndarray, list[str]]:
    """B's cones for the new layout: each of ``moved`` (where the refined map puts A's cones) unless it lies
    more than ``max_move`` sqrt(area(B)) (3D) from B's ``current`` cone, which is then kept. Returns the cones
    ``(3,) int64`` and one note per kept cone. The refined map may be accurate on average and still send one
    cone to another limb (TOSCA 8_gorilla_02 -> 8_man_06: the right elbow 0.63 sqrt(area) away, Acc 0.131 ->
    0.216), and the cone loss would then pin the whole map there."""
    moved, current = np.asarray(moved, np.int64), np.asarray(current, np.int64)
    V_b = np.asarray(V_b, np.float64)
    dist = np.linalg.norm(V_b[moved] - V_b[current], axis=1) / np.sqrt(face_areas(V_b, np.asarray(F_b, np.int64)).sum())
    far = dist > max_move
    notes = [f"cone {k} kept at {int(current[k])} (the refined image {int(moved[k])} lies {dist[k]:.3f} sqrt(area) "
             f"away, more than {max_move:g})" for k in np.flatnonzero(far)]
    return np.where(far, current, moved), notes


def match_disagreement(VA, FA, VB, FB, maps: dict, matches: dict) -> float:
    """How far a pair of dense maps lies from the fuzzy matches, without ground truth: the median, over the
    matches in both directions, of the 3D distance between the image of a match's source (its nearest corner)
    and its target, / sqrt(area) of the target shape.

    ``maps``: the dense-map arrays (``map_ab_face`` ...); ``matches``: lift-matches' ``src_face``, ``src_bary``,
    ``tgt_face``, ``tgt_bary``. distill-map was fitted to these matches, so a refined map that is better than
    its start may still lie a little farther from them (FAUST: 0.82-1.07 times distill-map's; TOSCA's gorilla_01
    pairs: 1.13-1.39 times); a refinement that went astray lies far farther (TOSCA 8_gorilla_03 -> 8_woman_02:
    2.5 times, Acc 0.084 -> 0.557)."""
    VA, VB = np.asarray(VA, np.float64), np.asarray(VB, np.float64)
    FA, FB = np.asarray(FA, np.int64), np.asarray(FB, np.int64)
    src_face, tgt_face = np.asarray(matches["src_face"], np.int64), np.asarray(matches["tgt_face"], np.int64)
    src = barycentric_interpolate(VA, FA, src_face, np.asarray(matches["src_bary"], np.float64))
    tgt = barycentric_interpolate(VB, FB, tgt_face, np.asarray(matches["tgt_bary"], np.float64))
    src_vertex = FA[src_face, np.argmax(matches["src_bary"], axis=1)]
    tgt_vertex = FB[tgt_face, np.argmax(matches["tgt_bary"], axis=1)]
    image_ab = barycentric_interpolate(VB, FB, maps["map_ab_face"][src_vertex], maps["map_ab_bary"][src_vertex])
    image_ba = barycentric_interpolate(VA, FA, maps["map_ba_face"][tgt_vertex], maps["map_ba_bary"][tgt_vertex])
    return float(np.median(np.r_[np.linalg.norm(image_ab - tgt, axis=1) / np.sqrt(face_areas(VB, FB).sum()),
                                 np.linalg.norm(image_ba - src, axis=1) / np.sqrt(face_areas(VA, FA).sum())]))


def match_fit(V_t, F_t, dense_map, vertex_map) -> float:
    """How closely a distilled dense map follows the vertex map it was distilled from: the mean 3D distance
    between each source vertex's image and its matched vertex, / sqrt(area) of the target.

    refine-map's second distillation fits h to the refined vertex maps; on FAUST its maps lie 0.010-0.018 from them,
    on TOSCA's gorilla -> human pairs 0.05-0.15. Where h settled into another map instead (TOSCA 8_gorilla_05 ->
    8_woman_08: the gorilla's head onto a woman's arm beside it, Acc 0.116 -> 0.216) it lies 0.22."""
    return mean_displacement(V_t, F_t, dense_map, vertex_map_to_dense(vertex_map, len(V_t), F_t))


def match_fits(V_a, F_a, V_b, F_b, dense_maps, vertex_maps) -> dict:
    """:func:`match_fit` of both directions, ``{"ab": ..., "ba": ...}``: ``dense_maps`` holds ``map_ab_face``,
    ``map_ab_bary``, ``map_ba_face``, ``map_ba_bary`` (an artifact or a dict), ``vertex_maps`` each direction's
    refined vertex map."""
    return {tag: match_fit(V_t, F_t, (dense_maps[f"map_{tag}_face"], dense_maps[f"map_{tag}_bary"]), vertex_maps[tag])
            for tag, V_t, F_t in (("ab", V_b, F_b), ("ba", V_a, F_a))}


def fit_check(fits: dict, max_fit: float, accepted: dict | None = None) -> str | None:
    """Why the refined maps lose to distill-map's for not following their own matches (``fits``: direction ->
    :func:`match_fit`), or None. With ``accepted`` (direction -> bool) only the directions h was fitted to count."""
    if accepted is not None:
        fits = {tag: fit for tag, fit in fits.items() if accepted[tag]}
    worst = max(fits, key=fits.get, default=None)
    if worst is not None and fits[worst] > max_fit:
        name = {"ab": "A -> B", "ba": "B -> A"}.get(worst, worst)
        return (f"the refined {name} map lies {fits[worst]:.3f} sqrt(area) from the refined correspondences it was "
                f"distilled from (mean; more than {max_fit:g}): h found another map")
    return None


def flip_check(n_refined: int, n_distill: int, n_triangles: int, max_extra: float) -> str | None:
    """Why the refined maps lose to distill-map's for folding more of A's ``n_triangles`` triangles in the square
    (``n_refined`` and ``n_distill`` flipped, both after the same untangling): more than ``max_extra`` of them (a
    fraction) beyond distill-map's; or None.

    A fold that untangling cannot repair covers part of B twice and leaves another part uncovered: on SHREC'07
    225 -> 224 the refined h folded 313 of A's 12148 triangles in one patch (Bij 0.028, Acc 0.091) where
    distill-map's folded none (Bij 0.001, Acc 0.082). A handful more is not worth distill-map's larger error:
    TOSCA 8_gorilla_02 -> 8_woman_09 keeps 1 (Acc 0.077 against 0.114)."""
    extra = n_refined - n_distill
    if extra > max_extra * n_triangles:
        return (f"the refined maps leave {n_refined} of A's {n_triangles} triangles flipped in the square, "
                f"distill-map's {n_distill}: more than {max_extra:g} of them beyond")
    return None


def directions_pass(accepted_ab: bool, accepted_ba: bool, require_both: bool) -> bool:
    """Whether refine-map distils again: both directions passed their checks, or one where
    ``refine_map.require_both_directions`` is off."""
    return (accepted_ab and accepted_ba) if require_both else (accepted_ab or accepted_ba)


def final_check(before: float, after: float, max_ratio: float, max_increase: float) -> str | None:
    """Why the refined maps lose to distill-map's (:func:`match_disagreement` ``before`` and ``after``), or
    None: they lose where they lie more than ``max_ratio`` times as far from the matches *and* more than
    ``max_increase`` sqrt(area) farther (on near-perfect maps a small absolute rise is a large ratio)."""
    if after > max_ratio * before and after - before > max_increase:
        return (f"the refined maps lie {after:.3f} sqrt(area) from the fuzzy matches (median), distill-map's "
                f"{before:.3f}: more than {max_ratio:g} times and {max_increase:g} farther")
    return None


# the final check's criteria, in the order refine-map applies them (:func:`final_verdict`)
FINAL_CHECK_CRITERIA = ("matches", "fit", "flips")


def final_verdict(before: float, after: float, fits: dict | None, accepted: dict, n_flipped: int | None,
                  distill_flipped, n_triangles: int, params: dict) -> tuple[str, str | None] | None:
    """refine-map's final check: ``(criterion, why)`` of the first of :data:`FINAL_CHECK_CRITERIA` that keeps
    distill-map's maps, or None where the refined maps pass them all.

    - ``"matches"``: :func:`final_check` of the median distances from the fuzzy matches, ``before`` (distill-map's
      maps) and ``after`` (the refined ones);
    - ``"fit"``: :func:`fit_check` of ``fits`` (direction -> :func:`match_fit`), counting the ``accepted``
      directions (direction -> bool) only;
    - ``"flips"``: :func:`flip_check` of the refined maps' ``n_flipped`` of A's ``n_triangles`` against
      ``distill_flipped()``, distill-map's after the same untangling: a callable, since it costs an extraction of
      distill-map's maps and only refined maps that fold and pass the other criteria need it.

    ``params`` holds refine-map's ``final_check_max_ratio``, ``final_check_max_increase``, ``final_check_max_fit``
    and ``final_check_max_extra_flipped``. ``fits`` or ``n_flipped`` None means unknown (an artifact written before
    the criterion): ``(criterion, None)`` for the first criterion that could not be judged."""
    why = final_check(before, after, params["final_check_max_ratio"], params["final_check_max_increase"])
    if why:
        return "matches", why
    if fits is None:
        return "fit", None
    why = fit_check(fits, params["final_check_max_fit"], accepted)
    if why:
        return "fit", why
    if n_flipped is None:
        return "flips", None
    if n_flipped > 0:
        why = flip_check(n_flipped, distill_flipped(), n_triangles, params["final_check_max_extra_flipped"])
        if why:
            return "flips", why
    return None
