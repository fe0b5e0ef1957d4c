"""refine-map (per pair): ZoomOut guided by distill-map's dense maps (both directions, each checked
without ground truth: no orientation reversal, no large move away from our map); then B cut and laid
out again with its cones at the refined images of A's (``relayout_b``), and h distilled afresh onto that
layout with the accepted refined correspondences as matches (or, with ``relayout_b`` false, from
distill-map's weights on cut-slim's layout), so the final dense maps A -> B and B -> A are seamless again.
With ``rounds`` above 1 the same is done again from the last round's maps while each round passes the final
check (a round that fails it leaves the previous round's maps, or distill-map's). A first round that refines
nothing or fails the final check can run once more with ZoomOut held closer to distill-map's maps
(``fallback_guide_weight``). Checkpoints beside the output.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
from pathlib import Path

import numpy as np

from nssm.layout import DENSE_MAP_FIELDS, MAP_STAT_ATTRS, UNTANGLE_ATTRS, Field, Layout, loss_fields
from nssm.config import typed_params
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="refine-map", section="refine_map", inputs={"intake_a": "intake artifact of A", "intake_b": "intake artifact of B", "cut_a": "cut-slim artifact of A", "cut_b": "cut-slim artifact of B", "distill": "distill-map artifact of the pair", "matches": "lift-matches artifact of the pair (the final check)"}, outputs={"out": "refine-map artifact (.h5)"},
    optional_inputs={"surface_b": "overfit-fB artifact (needed when distill-map ran with surface: neural)",
                     "features_a": "vit-features artifact of A (its body landmarks guide ZoomOut)",
                     "features_b": "vit-features artifact of B"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="refine-map",
        doc=(
            "One per pair. ZoomOut (pyFM) guided by distill-map's dense maps (refine_map.start), checked per direction without ground "
            "truth (3D inversions, displacement from our map; nssm.maps.refine), then B laid out again with its cones at the "
            "refined images of A's (attr `relayout_b`) and h distilled afresh with the accepted refined vertex "
            "correspondences as matches; the final dense maps as in distill-map. Where both directions are rejected, or the final check finds the refined maps far farther from the fuzzy matches than distill-map's, far from their own refined correspondences, or folding many more triangles (attr `final_check`), distill-map's maps are kept (attr `refined` false). With refine_map.rounds above 1 each further round starts ZoomOut from the last passed round's maps and is checked against them the same way; the scalar attrs of ZoomOut and the final check, and the `zoomout_vertex_*` fields, are the last round's that ran (attr `rounds`), the maps the last passed round's (attr `rounds_refined`)."
        ),
        fields=DENSE_MAP_FIELDS + (
            Field("zoomout_vertex_ab", "int64", ("n_a",), "ZoomOut's vertex map A -> B (our map's nearest vertex if rejected)"),
            Field("zoomout_vertex_ba", "int64", ("n_b",), "ZoomOut's vertex map B -> A (likewise)"),
            *loss_fields(optional=True),  # of the second distillation; absent when nothing was refined
            Field("mapped_uv_a", "float64", ("n_cut_a", 2), "h of every cut vertex of A (before the warp)"),
            Field("cones_b", "int64", (3,), "B's cones in the layout the final h maps onto (moved where relayout_b)"),
            Field("h_weights", "float32", ("p",), "parameters of the final h, flattened in module order"),
        ),
        attrs=(
            ("refined", "true when both directions were accepted (one with refine_map.require_both_directions false), h was "
                        "distilled again and the final check passed"),
            ("final_check", "passed, rejected (why; whose maps were kept), nothing refined, or off (refine_map.final_check): the "
                    "verdict that decided the maps kept (round_checks_json: every round's)"),
            ("rounds", "refinement rounds run (refine_map.rounds; fewer where a round refined nothing or failed the final check)"),
            ("rounds_refined", "the round whose maps were kept (0: distill-map's)"),
            ("round_checks_json", "each round's final check verdict, in order (round 1's second try where it ran again)"),
            ("first_try", "where round 1 refined nothing or failed the final check and was run again with the guide at "
                          "refine_map.fallback_guide_weight: the first try's verdict; empty otherwise"),
            ("guide_weight_used", "the guide weight of the rounds whose maps and checks are reported (refine_map.guide_weight, "
                                  "or fallback_guide_weight where round 1 ran again)"),
            ("match_disagreement_distill", "median 3D distance of the maps the last round started from (distill-map's in "
                                           "round 1) from the fuzzy matches, / sqrt(area) "
                                           "(nssm.maps.refine.match_disagreement; absent when nothing was refined)"),
            ("match_disagreement_refined", "the same for the refined maps"),
            ("match_fit_ab", "(where the final check ran) mean 3D distance of the refined A -> B map from the refined vertex "
                             "map it was distilled from, / sqrt(area(B)) (nssm.maps.refine.match_fit)"),
            ("match_fit_ba", "the same for B -> A, / sqrt(area(A))"),
            ("n_flipped_refined", "(where the final check ran) flipped triangles of the refined maps in the square, "
                                  "after untangling (n_flipped is of the maps kept)"),
            ("n_flipped_distill", "(where the final check ran and the refined maps have flipped triangles) those of "
                                  "the maps the round falls back to (distill-map's, untangled the same way; a later round: the previous round's) "
                                  "(refine_map.final_check_max_extra_flipped)"),
            ("accepted_ab", "the A -> B refinement passed the check"),
            ("accepted_ba", "the B -> A refinement passed the check"),
            ("reason_ab", "why (accepted, or what failed)"),
            ("reason_ba", "why"),
            ("inv_ab_before", "3D inversion fraction of distill-map's A -> B map"),
            ("inv_ab_after", "the same for ZoomOut's vertex map"),
            ("displacement_ab", "mean distance between the two A -> B images, / sqrt(area(B))"),
            ("inv_ba_before", "3D inversion fraction of distill-map's B -> A map"),
            ("inv_ba_after", "the same for ZoomOut's vertex map"),
            ("displacement_ba", "mean distance between the two B -> A images, / sqrt(area(A))"),
            *MAP_STAT_ATTRS,
            ("relayout_b", "B was cut and laid out again with its cones at the refined images of A's, h distilled afresh"),
            ("relayout_reason", "what was done about B's layout, and why"),
            ("iterations", "iterations of the second distillation, summed over the rounds and tries (0 when nothing was distilled; "
                           "kept where the final check undid it, as the time was spent)"),
            ("train_seconds", "seconds of its training loops, summed likewise (0 when nothing was distilled)"),
            ("device", "where its training loop ran: cpu or cuda:N (the config key device); none when nothing "
                       "was distilled"),
            ("n_refined_matches", "matches it was distilled from"),
            ("zoomout_seconds", "seconds of the spectral part"),
            ("landmark_columns_json", "the body landmarks shared by A and B whose proximity fields guided ZoomOut "
                                      "(names; empty without the vit-features inputs or shared landmarks)"),
            ("h_config_json", "MapNet configuration, to rebuild h from h_weights"),
            *UNTANGLE_ATTRS,
        ),
    ),
)


def refine_distill_params(params: dict, distill_params: dict, warm_start: bool):
    """The second distillation's settings: refine-map's own (``params``) where it has them, distill-map's
    (``distill_params``, as its artifact recorded them) for the rest. A warm-started h skips the warm-up that a
    fresh one (B laid out again, or another architecture) needs."""
    from nssm.maps.distill import DistillParams

    return DistillParams(
        iterations=params["iterations"], lr=params["lr"], warmup=0 if warm_start else distill_params["warmup"],
        n_matches=params["n_matches"], n_domain=params["n_domain"] or distill_params["n_domain"],
        n_neighbours=distill_params["n_neighbours"], neighbour_sigma=distill_params["neighbour_sigma"],
        n_boundary=distill_params["n_boundary"], weight_matches=params["weight_matches"],
        weight_fold=distill_params["weight_fold"], weight_cones=params["weight_cones"],
        weight_seamless=params["weight_seamless"], constraint_growth=params["constraint_growth"],
        weight_smooth=params["weight_smooth"], outlier_every=params["outlier_every"],
        outlier_fraction=params["outlier_fraction"], checkpoint_every=distill_params["checkpoint_every"],
    )


def fresh_h_config(params: dict, base_config, fourier_octaves: int | None = None):
    """The network of a fresh h (B laid out again, or Fourier input features): ``base_config`` (a
    :class:`MapNetConfig`, distill-map's h) at refine-map's width and depth (``h_width``, ``h_blocks``), with
    ``fourier_octaves`` where given."""
    octaves = base_config.fourier_octaves if fourier_octaves is None else fourier_octaves
    return dataclasses.replace(base_config, width=params["h_width"], n_blocks=params["h_blocks"], fourier_octaves=octaves)


@dataclasses.dataclass
class KeptMaps:
    """The maps of the last refined round that passed the final check (``round``, from 1), with what a further
    round starts from: B's layout h maps onto (``cut_b``, ``cones_b``), h's configuration and weights, and the
    surfaces h was fitted against."""

    round: int
    arrays: dict  # DENSE_MAP_KEYS, mapped_uv_a, h_weights (and the loss curves, for a refined round)
    stats: dict  # nssm.maps.distill.map_stats
    cones_b: np.ndarray
    cut_b: object
    config: object  # nssm.maps.distill.MapNetConfig
    surfaces: tuple | None
    relaid: bool
    relayout_reason: str


def run(inputs: dict, out: Path, params: dict, ctx: Context) -> dict:
    import torch

    from nssm.accel import device_name, torch_device
    from nssm.artifact import read_artifact, write_artifact
    from nssm.maps.distill import (
        DENSE_MAP_KEYS,
        MapNetConfig,
        SurfaceInputError,
        distill,
        distilled_maps,
        map_net_config,
        read_cut_side,
        result_arrays,
    )
    from nssm.maps.refine import (directions_pass, final_verdict, match_disagreement, match_fits, refine_dense_maps,
                                  round_trip_keep, vertex_matches)
    from nssm.views.pose import landmark_names_json

    intake_a_path, intake_b_path, cut_a_path, cut_b_path = (inputs[k] for k in ("intake_a", "intake_b", "cut_a", "cut_b"))
    distill_path, surface_b_path = inputs["distill"], inputs.get("surface_b")
    threads = ctx.threads
    torch.set_num_threads(threads)
    a = read_artifact(intake_a_path, "intake")
    b = read_artifact(intake_b_path, "intake")
    d = read_artifact(distill_path, "distill-map")
    VA, FA, VB, FB = a["vertices"], a["faces"], b["vertices"], b["faces"]
    landmarks, columns = shared_landmark_fields(inputs.get("features_a"), inputs.get("features_b"), len(VA), len(VB))
    features = {k: inputs[k] for k in ("features_a", "features_b") if inputs.get(k)}
    inputs = {"intake_a": intake_a_path, "intake_b": intake_b_path, "cut_a": cut_a_path, "cut_b": cut_b_path,
              "distill": distill_path, "matches": inputs["matches"], **({"surface_b": surface_b_path} if surface_b_path else {}), **features}
    # distill-map's maps untangled the same way: extracted at most once, where a fold needs them or they are kept
    distill_own = functools.cache(lambda: distilled_maps(d, cut_a_path, cut_b_path, params["untangle"]))
    # read once, where a round first needs them
    cut_sides = functools.cache(lambda: (read_cut_side(cut_a_path), read_cut_side(cut_b_path)))
    fuzzy_matches = functools.cache(lambda: read_artifact(inputs["matches"], "lift-matches",
                                                          fields=["src_face", "src_bary", "tgt_face", "tgt_bary"]))
    dparams = d.params
    checkpoint = ctx.checkpoint_path(out)
    checkpoints = []
    device = torch_device(ctx.device)
    guide = {k: d[k] for k in DENSE_MAP_KEYS}  # the maps a round's ZoomOut starts from
    kept = None  # KeptMaps of the last refined round that passed (None: distill-map's, extracted when needed)
    guide_disagreement = None  # the guide's distance from the fuzzy matches: a passed round's is the next one's
    arrays, attrs, verdicts = {}, {}, []
    iterations, train_seconds, n_rounds = 0, 0.0, 0
    zoomout_params = refine_params(params)
    # a first round that refines nothing or fails the final check is run once more with a stronger guide
    fallback_weight = float(params["fallback_guide_weight"])
    first_try = None  # the first try's verdict, where round 1 was run again
    spectral = {}  # both shapes' eigenpairs, computed in the first round and reused by the next
    round_no = 1
    while round_no <= params["rounds"]:
        n_rounds = round_no
        ref = refine_dense_maps(VA, FA, VB, FB, (guide["map_ab_face"], guide["map_ab_bary"]),
                                (guide["map_ba_face"], guide["map_ba_bary"]), zoomout_params, landmarks, spectral)
        accepted = (bool(ref["accepted_ab"]), bool(ref["accepted_ba"]))
        refined = directions_pass(*accepted, params["require_both_directions"])
        if any(accepted) and not refined:
            log.warning("refine-map: only one direction passed the check (A->B %s; B->A %s): keeping %s maps "
                        "(refine_map.require_both_directions)", ref["reason_ab"], ref["reason_ba"], _whose(kept))
        # what the artifact reports of ZoomOut and its checks is the last round's
        arrays = {"zoomout_vertex_ab": ref["vertex_ab"], "zoomout_vertex_ba": ref["vertex_ba"]}
        attrs = {k: ref[k] for k in ("accepted_ab", "accepted_ba", "reason_ab", "reason_ba", "inv_ab_before",
                                     "inv_ab_after", "inv_ba_before", "inv_ba_after", "displacement_ab",
                                     "displacement_ba")}
        attrs["zoomout_seconds"] = float(ref["seconds"])
        attrs["landmark_columns_json"] = landmark_names_json(columns)
        # a round passes ("passed", or "off" without the final check) or fails with the reason as its verdict
        failure, passed = (None, "passed") if refined else ("nothing refined", None)
        if refined:
            (cut_a, art_a), (cut_b, art_b) = cut_sides()
            if kept is None:
                cones_b = np.asarray(json.loads(art_b.attrs["cones"]), np.int64)
                surfaces = None
                if dparams.get("surface", "pl") == "neural":
                    from nssm.maps.neural_surface import FrozenSurface
                    from nssm.maps.neural_surface import read_surface

                    if surface_b_path is None:
                        raise SurfaceInputError("distill-map used surface: neural: give refine-map the overfit-fB artifact (--surface-b)")
                    surfaces = (None, FrozenSurface(read_surface(surface_b_path, "B")))
                base_config, base_weights = map_net_config(d), d["h_weights"]
            else:  # a further round: a warm start continues the kept round's h on its layout of B
                cut_b, cones_b, surfaces = kept.cut_b, kept.cones_b, kept.surfaces
                base_config, base_weights = kept.config, kept.arrays["h_weights"]
            keep = round_trip_keep(VA, FA, VB, FB, ref["vertex_ab"], ref["vertex_ba"], params["max_round_trip"])
            matches = vertex_matches(ref["vertex_ab"], ref["vertex_ba"], FA, FB, ref["accepted_ab"], ref["accepted_ba"], keep)
            octaves = params["fourier_octaves"]
            new_cut_b, new_cones_b, relayout_reason = None, None, "off (refine_map.relayout_b false)"
            if params["relayout_b"]:
                new_cut_b, new_cones_b, relayout_reason = relayout_b(VA, FA, VB, FB, art_a, art_b, ref, matches,
                                                                     params["max_cone_move"])
            relaid = new_cut_b is not None
            if relaid:  # a fresh h onto B's new layout, B's piecewise-linear surface (f_B fits the old one)
                cut_b, cones_b = new_cut_b, new_cones_b
                config = fresh_h_config(params, map_net_config(d))
                start, surfaces = None, None
            elif octaves and kept is None:  # a fresh h with Fourier input features: no warm start (another architecture)
                config, start = fresh_h_config(params, MapNetConfig(), octaves), None
            else:
                config, start = base_config, base_weights
            dp = refine_distill_params(params, dparams, warm_start=start is not None)
            round_checkpoint = (checkpoint if round_no == 1 and first_try is None else
                                checkpoint.with_name(f"{out.name}.round{round_no}{'-retry' if round_no == 1 else ''}.checkpoint"))
            checkpoints.append(round_checkpoint)
            result = distill(cut_a, cut_b, matches, dp, seed=params["seed"], checkpoint_path=round_checkpoint,
                             model_config=config, surfaces=surfaces, initial_weights=start, device=device)
            iterations, train_seconds = iterations + int(result.iterations), train_seconds + float(result.seconds)
            refined_arrays, stats = result_arrays(result, cut_a, cut_b, int(art_a["vertex_origin"].max()) + 1,
                                                  int(art_b["vertex_origin"].max()) + 1, untangle_folds=params["untangle"])
            candidate = KeptMaps(round_no, refined_arrays, stats, cones_b, cut_b, result.model_config, surfaces, relaid,
                                 relayout_reason)
            attrs.update(device=device_name(device), n_refined_matches=int(len(matches["src_face"])))
            if not params["final_check"]:
                passed, after = "off", None
            else:
                if guide_disagreement is None:
                    guide_disagreement = match_disagreement(VA, FA, VB, FB, guide, fuzzy_matches())
                before, after = guide_disagreement, match_disagreement(VA, FA, VB, FB, refined_arrays, fuzzy_matches())
                attrs.update(match_disagreement_distill=before, match_disagreement_refined=after)
                fits = match_fits(VA, FA, VB, FB, refined_arrays, {tag: ref[f"vertex_{tag}"] for tag in ("ab", "ba")})
                attrs.update(match_fit_ab=fits["ab"], match_fit_ba=fits["ba"], n_flipped_refined=stats["n_flipped"])
                # the maps this round falls back to: distill-map's (extracted only where a fold needs them) or the last round's
                kept_flipped = ((lambda: distill_own()[1]["n_flipped"]) if kept is None else (lambda: kept.stats["n_flipped"]))
                verdict = final_verdict(before, after, fits, {tag: bool(ref[f"accepted_{tag}"]) for tag in ("ab", "ba")},
                                        stats["n_flipped"], kept_flipped, len(FA), params)
                if kept is not None or distill_own.cache_info().currsize:
                    attrs["n_flipped_distill"] = kept_flipped()
                why = verdict[1] if verdict else None
                if why:
                    log.warning("refine-map: round %d: %s; keeping %s maps", round_no, why, _whose(kept))
                    failure = f"rejected: {why}; {_whose(kept)} maps kept"
        if failure is None:
            verdicts.append(passed)
            kept, guide, guide_disagreement = candidate, refined_arrays, after
            round_no += 1
            continue
        verdicts.append(failure)
        if retry_first_round(round_no, first_try, fallback_weight):  # round 1 once more, with a stronger guide
            first_try, zoomout_params = verdicts.pop(), stronger_guide(zoomout_params, fallback_weight)
            continue
        break
    last = verdicts[-1]
    if kept is None:
        maps, stats, cones_b = distill_own()
        if last != "nothing refined":
            relayout_reason = f"{relayout_reason}; then undone by the final check"
        else:
            relayout_reason = "nothing refined"
    else:
        maps, stats, cones_b = kept.arrays, kept.stats, kept.cones_b
        relayout_reason = kept.relayout_reason
        if kept.round < n_rounds:
            relayout_reason += f" (round {kept.round}; round {n_rounds}: {last})"
    arrays.update(maps)
    attrs.update(stats, iterations=iterations, train_seconds=train_seconds)
    attrs.setdefault("device", "none")
    attrs.setdefault("n_refined_matches", 0)
    # the verdict that decided the maps kept: a round that found nothing to refine decides nothing
    decisive = verdicts[kept.round - 1] if kept is not None and last == "nothing refined" else last
    attrs["final_check"] = decisive if params["final_check"] else "off"
    refined = kept is not None
    attrs.update(refined=refined, relayout_b=refined and kept.relaid, relayout_reason=relayout_reason,
                 rounds=n_rounds, rounds_refined=kept.round if refined else 0, round_checks_json=json.dumps(verdicts),
                 guide_weight_used=float(zoomout_params.guide_weight), first_try=first_try or "")
    arrays["cones_b"] = cones_b
    attrs["h_config_json"] = json.dumps(kept.config.__dict__) if refined else d.attrs["h_config_json"]
    write_artifact(out, "refine-map", arrays, params=params, seed=params["seed"], inputs=inputs, attrs=attrs,
                   code_fingerprint=ctx.fingerprint, clock=ctx.clock)
    for path in checkpoints:
        path.unlink(missing_ok=True)
    log.info("refine-map: %s (A->B %s; B->A %s); flipped %d, overlap %d", f"round {kept.round}'s maps" if refined else "kept distill-map's maps",
             ref["reason_ab"], ref["reason_ba"], stats["n_flipped"], stats["n_overlap"])
    return attrs


def retry_first_round(round_no: int, first_try, fallback_weight: float) -> bool:
    """Whether a first round that failed is run once more, at refine_map.fallback_guide_weight (> 0)."""
    return round_no == 1 and first_try is None and fallback_weight > 0


def stronger_guide(zoomout_params, fallback_weight: float):
    log.info("refine-map: round 1 again with the guide at %g (refine_map.fallback_guide_weight)", fallback_weight)
    return dataclasses.replace(zoomout_params, guide_weight=fallback_weight)


def _whose(kept) -> str:
    return "distill-map's" if kept is None else f"round {kept.round}'s"


def relayout_b(VA, FA, VB, FB, art_a, art_b, ref: dict, matches: dict, max_cone_move: float):
    """B cut and laid out again (cut-slim's settings) with its cones where the refined map puts A's:
    ``(CutSide, cones (3,), reason)``, or ``(None, None, reason)`` where that cannot be done. Where
    cut-slim guided B's cut by the fuzzy matches (``guide_b: matches``), the new cut follows the images
    of A's cut paths under the refined correspondences ``matches`` instead. A moved cone farther than
    ``max_cone_move`` from B's current one stays where it was (:func:`nssm.maps.refine.guarded_cones`)."""
    from nssm.maps.distill import cut_side
    from nssm.maps.refine import guarded_cones, transferred_cones
    from nssm.param.cut import CutError, matched_cut_guide
    from nssm.param.slim import ParameterisationError
    from nssm.param.square import guide_kwargs, guided_square_layout, slim_kwargs

    cones_a = json.loads(art_a.attrs["cones"])
    cones = transferred_cones(cones_a, VA, ref["vertex_ab"], ref["vertex_ba"], bool(ref["accepted_ab"]))
    cones, kept = guarded_cones(cones, json.loads(art_b.attrs["cones"]), VB, FB, max_cone_move)
    kept_note = f"; {'; '.join(kept)}" if kept else ""
    if len(set(cones.tolist())) < len(cones):
        return None, None, f"the refined map sends two of A's cones to one vertex of B ({cones.tolist()}){kept_note}: warm start"
    centre, guide, how = int(art_b.attrs["centre"]), None, ""
    if art_b.params.get("guide_b", "none") == "matches":
        guide = matched_cut_guide(VA, FA, cones_a, centre, matches, VB, FB, **guide_kwargs(art_b.params))
        how = ", cut along the refined images of A's cut paths"
    try:
        arrays, _, report, chosen = guided_square_layout(VB, FB, cones, centre, guide, slim_kwargs(art_b.params))
    except (CutError, ParameterisationError) as e:
        return None, None, f"B could not be laid out with the moved cones {cones.tolist()} ({e}){kept_note}: warm start"
    if guide is not None and chosen != "matches":
        how = ", along shortest paths (the guided cut failed)"
    side = cut_side(arrays)
    log.info("refine-map: B laid out again with cones %s (were %s)%s, %d flipped%s", cones.tolist(),
             art_b.attrs["cones"], how, report["n_flipped"], kept_note)
    return side, cones, f"B laid out again with cones {cones.tolist()}{how} ({report['n_flipped']} flipped){kept_note}"


def shared_landmark_fields(features_a, features_b, n_a: int, n_b: int):
    """``((on A, on B) or None, columns)``: the vertex_landmark columns both vit-features artifacts may compare."""
    from nssm.artifact import read_artifact
    from nssm.views.pose import shared_columns

    if not features_a or not features_b:
        return None, np.zeros(0, np.int64)
    fields = ["landmark_usable", "vertex_landmark"]
    fa, fb = (read_artifact(p, "vit-features", fields=fields) for p in (features_a, features_b))
    columns = shared_columns(fa, fb)
    if not len(columns):
        return None, columns
    for feats, path, n in ((fa, features_a, n_a), (fb, features_b, n_b)):
        if len(feats["vertex_landmark"]) != n:
            raise ValueError(f"{path} has landmark fields of {len(feats['vertex_landmark'])} vertices, the intake "
                             f"{n}; recompute vit-features from this intake")
    return (fa["vertex_landmark"][:, columns], fb["vertex_landmark"][:, columns]), columns


def refine_params(params: dict):
    from nssm.maps.refine import RefineParams

    return typed_params(RefineParams, params)
