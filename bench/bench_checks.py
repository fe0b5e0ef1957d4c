"""Cone selection and refine-map's checks, judged by the ground truth, on a finished results folder.

For each pair of the chosen rows:

* **cones** (``--cones``): the geodesic distance (heat method, / sqrt(area of B)) between each stored cone of B and
  the ground truth's image of its cone of A, for the stored cone-selection artifact (body landmarks where
  ``selection`` is landmarks) and for the cones the fuzzy matches alone give (the stage's ``pair_cones`` in-process,
  without the landmarks, the stage's layout check and thresholds);
* **refine-map's decisions**: which ZoomOut directions passed its per-direction check, the final check's
  numbers (``nssm.maps.refine.match_disagreement`` of distill-map's and of refine-map's maps: the artifact's own where
  its final check ran, else recomputed from the stored maps, so older artifacts are scored too), how far the refined
  maps lie from the refined vertex maps they were distilled from (``nssm.maps.refine.match_fit``, the same way; not
  known where the artifact stored distill-map's maps), the flipped triangles in the square left by the refined maps
  and by distill-map's untangled the same way (the artifact's ``n_flipped_distill`` where it has one, else recomputed
  where the refined maps fold), and its verdict under the current config, beside the Acc of distill-map's and of
  refine-map's maps (``evaluate-nssm_distill``, ``evaluate-nssm``).

    python bench/bench_checks.py --dataset tosca_noniso --rows 0-3,46-49 --results /tmp/T --cones --out bench/results/checks_tosca_noniso.md

No timing is recorded, so the load does not matter.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from benchlib import REPO, command_line, commit, dev_rows, publish

sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))


# the verdict column's names of the final check's criteria (nssm.maps.refine.FINAL_CHECK_CRITERIA)
VERDICT_NAMES = {"matches": "final check", "fit": "fit", "flips": "flips"}


def cone_errors(VA, VB, FB, gx, gy, cones_a, cones_b, sqrt_area_b) -> np.ndarray:
    """Geodesic distance on B between each cone of B and the ground truth's image of the cone of A."""
    from scipy.spatial import cKDTree

    from nssm.geometry.geodesics import GeodesicSolver

    _, j = cKDTree(VA[gx]).query(VA[np.asarray(cones_a)])
    solver = GeodesicSolver(VB, FB)
    return np.array([solver.field(int(gy[k]))[int(c)] for k, c in zip(j, cones_b)]) / sqrt_area_b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--rows", required=True, help="0-based rows of the pair list: 0-16 or 0,3,7")
    ap.add_argument("--results", type=Path, required=True, help="the results folder of a finished run")
    ap.add_argument("--cones", action="store_true", help="also score the cones (needs vit-features with landmarks)")
    ap.add_argument("--note", default="", help="where the results folder's artifacts come from (recorded)")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    import h5py
    from bench_up_match import ground_truth_ids

    from nssm.artifact import read_artifact
    from nssm.config import stage_params
    from nssm.maps.distill import distilled_maps
    from nssm.maps.refine import directions_pass, final_verdict, match_disagreement, match_fits
    from nssm.stages.cone_selection import pair_cones

    cfg, entry, chosen = dev_rows(args.dataset, args.rows)
    cone_params = stage_params(cfg, "cone_selection", args.dataset)
    refine_params = stage_params(cfg, "refine_map", args.dataset)
    base = args.results / args.dataset
    lines = [f"# Cones and refine-map's checks on {args.dataset}, rows {args.rows}", "",
             f"`{command_line()}` at commit {commit()}.", "", *([f"Artifacts: {args.note}", ""] if args.note else []),
             __doc__.split("\n\n")[1].replace("\n", " "), "",
             f"Final check: rejected where refined > {refine_params['final_check_max_ratio']:g} x distill-map's and more "
             f"than {refine_params['final_check_max_increase']:g} farther, or where a refined map lies more than "
             f"{refine_params['final_check_max_fit']:g} from its refined vertex map, or where the refined maps fold more than "
             f"{refine_params['final_check_max_extra_flipped']:g} of A's triangles beyond distill-map's; require_both_directions: "
             f"{refine_params['require_both_directions']}.", ""]
    header = ["row", "half", "pair"]
    if args.cones:
        header += ["selection (landmarks)", "stored cones' error", "matches' cones' error"]
    header += ["A -> B / B -> A passed", "disagreement distill / refined (ratio)", "fit A -> B / B -> A",
               "flipped refined / distill (of A's)", "verdict now",
               "Acc distill / refined"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    stored_all, matches_all = [], []
    for row, half, src, tgt in chosen:
        shapes, pair = base / "shapes", base / "pairs" / src / tgt
        ia, ib = (read_artifact(shapes / s / "intake.h5", "intake") for s in (src, tgt))
        VA, FA, VB, FB = ia["vertices"], ia["faces"], ib["vertices"], ib["faces"]
        cells = [str(row), half, f"{src} -> {tgt}"]
        m = read_artifact(pair / "lift-matches.h5", "lift-matches")
        if args.cones:
            x_ids, y_ids = ground_truth_ids(args.dataset, Path(entry["root"]), src, tgt)
            gx, gy = ia["vertex_from_input"][x_ids], ib["vertex_from_input"][y_ids]
            ok = (gx >= 0) & (gy >= 0)
            gx, gy = gx[ok], gy[ok]
            sqrt_area = float(np.sqrt(ib.attrs["area"]))
            c = read_artifact(pair / "cone-selection.h5", "cone-selection")
            stored = cone_errors(VA, VB, FB, gx, gy, c["vertices_a"], c["vertices_b"], sqrt_area)

            plain = pair_cones(ia, ib, m["src_face"], m["tgt_face"], None, cone_params)  # the matches' cones
            from_matches = cone_errors(VA, VB, FB, gx, gy, plain.vertices_a, plain.vertices_b, sqrt_area)
            stored_all += list(stored)
            matches_all += list(from_matches)
            names = ", ".join(json.loads(c.attrs.get("cone_landmarks_json", "[]")))
            cells += [f"{c.attrs['selection'].split(' ')[0]} ({names})" if names else c.attrs["selection"].split(" ")[0],
                      " ".join(f"{e:.3f}" for e in stored), " ".join(f"{e:.3f}" for e in from_matches)]
        d = read_artifact(pair / "distill-map.h5", "distill-map")
        r = read_artifact(pair / "refine-map.h5", "refine-map")
        passed = (bool(r.attrs["accepted_ab"]), bool(r.attrs["accepted_ba"]))
        if "match_disagreement_refined" in r.attrs:  # the final check ran: its own numbers (a rejection stores distill's maps)
            before, after = float(r.attrs["match_disagreement_distill"]), float(r.attrs["match_disagreement_refined"])
        else:
            before, after = (match_disagreement(VA, FA, VB, FB, maps, m) for maps in (d, r))
        fits = None
        if "match_fit_ab" in r.attrs:
            fits = {"ab": float(r.attrs["match_fit_ab"]), "ba": float(r.attrs["match_fit_ba"])}
        elif bool(r.attrs["refined"]):  # an older artifact that kept its refined maps
            fits = match_fits(VA, FA, VB, FB, r, {tag: r[f"zoomout_vertex_{tag}"] for tag in ("ab", "ba")})
        flips = None  # (refined, distill-map's untangled): known where refine-map kept its refined maps or recorded their flips
        n_refined = r.attrs.get("n_flipped_refined", r.attrs["n_flipped"] if bool(r.attrs["refined"]) else None)
        if n_refined is not None:
            n_distill = r.attrs.get("n_flipped_distill")
            if n_distill is None and n_refined > 0:  # not recorded: only a fold needs it
                n_distill = distilled_maps(d, pair / "cut-slim-A.h5", pair / "cut-slim-B.h5", refine_params["untangle"])[1]["n_flipped"]
            flips = (int(n_refined), None if n_distill is None else int(n_distill))
        if not directions_pass(*passed, refine_params["require_both_directions"]):
            verdict = "distill-map's (directions)"
        else:
            rejected = final_verdict(before, after, fits, {"ab": passed[0], "ba": passed[1]},
                                     flips[0] if flips else None, lambda: flips[1], len(FA), refine_params)
            if rejected is None:
                verdict = "refined"
            elif rejected[1] is None:
                verdict = f"distill-map's (stored; {rejected[0]} unknown)"
            else:
                verdict = f"distill-map's ({VERDICT_NAMES[rejected[0]]})"
        acc = [f"{h5py.File(pair / f'evaluate-{method}.h5', 'r').attrs['acc']:.3f}" if (pair / f"evaluate-{method}.h5").exists()
               else "-" for method in ("nssm_distill", "nssm")]  # a run may not have evaluated distill-map's map
        cells += [" / ".join("yes" if p else "no" for p in passed), f"{before:.3f} / {after:.3f} ({after / before:.2f})",
                  f"{fits['ab']:.3f} / {fits['ba']:.3f}" if fits else "-",
                  f"{flips[0]} / {'-' if flips[1] is None else flips[1]} (of {len(FA)})" if flips else "-", verdict, f"{acc[0]} / {acc[1]}"]
        lines.append("| " + " | ".join(cells) + " |")
    if args.cones:
        lines += ["", f"Cone errors over the {len(chosen)} pairs: stored mean {np.mean(stored_all):.3f} (range "
                  f"{np.min(stored_all):.3f}-{np.max(stored_all):.3f}), from the matches mean {np.mean(matches_all):.3f} "
                  f"(range {np.min(matches_all):.3f}-{np.max(matches_all):.3f})."]
    lines += ["", "Acc refined is what refine-map stored: where the verdict now differs from what its artifact did, "
              "the table's Acc is of the older decision."]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
