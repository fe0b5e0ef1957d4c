"""The documented layout of every stage artifact: the single source of truth.

:mod:`nssm.artifact` validates every write and read against these entries, and
``docs/artifacts.md`` is generated from them (``python -m nssm.layouts > docs/artifacts.md``);
a test fails when the two differ. A stage whose implementation has not landed yet has no
layout here, and the docs say so.

Shapes use symbols for sizes that must agree across the datasets of one artifact
(``n`` vertices, ``m`` faces, ...) and integers for fixed sizes.
"""

from __future__ import annotations

from dataclasses import dataclass

# Bump when any layout changes incompatibly; readers refuse other versions.
LAYOUT_VERSION = 1

# The stages in pipeline order, as named on the command line and in file names.
STAGES = (
    "intake",
    "render-views",
    "vit-features",
    "align",
    "lift-matches",
    "cone-selection",
    "cut-slim",
    "overfit-fA",
    "overfit-fB",
    "distill-map",
    "refine-map",
    "evaluate",
)

# Baselines computed in the same DAG and evaluated by the same code (nssm/baselines.py, baseline_icp.py, baseline_bim.py).
BASELINE_STAGES = ("baseline-zoomout", "baseline-icp", "baseline-bim")


@dataclass(frozen=True)
class Field:
    name: str
    dtype: str
    shape: tuple
    doc: str
    optional: bool = False


@dataclass(frozen=True)
class Layout:
    stage: str
    doc: str
    fields: tuple[Field, ...]
    attrs: tuple[tuple[str, str], ...] = ()


LAYOUTS: dict[str, Layout] = {}


def _register(layout: Layout) -> None:
    assert layout.stage in STAGES + BASELINE_STAGES, layout.stage
    LAYOUTS[layout.stage] = layout


# The dense-map contract: every artifact that carries a map A -> B (and B -> A) has these fields,
# so evaluate reads ours and the baselines' the same way. A surface point is (face, barycentric).
DENSE_MAP_FIELDS = (
    Field("map_ab_face", "int64", ("n_a",), "for each vertex of A, the face of B it maps into"),
    Field("map_ab_bary", "float64", ("n_a", 3), "its barycentric coordinates in that face"),
    Field("map_ba_face", "int64", ("n_b",), "for each vertex of B, the face of A it maps into"),
    Field("map_ba_bary", "float64", ("n_b", 3), "its barycentric coordinates in that face"),
)


_register(
    Layout(
        stage="intake",
        doc=(
            "One per shape. The validated, repaired and normalised mesh every later stage uses: "
            "longest bounding-box side 1, bounding-box centre at the origin, +Y up. "
            "`[normalised, 1] = transform @ [input, 1]` (a rotation of the up axis onto +Y, a uniform scale and a "
            "translation); `transform_inverse` maps results back to the user's coordinates."
        ),
        fields=(
            Field("vertices", "float64", ("n", 3), "normalised vertex positions"),
            Field("faces", "int64", ("m", 3), "0-based triangles, outward-oriented"),
            Field("input_vertex_index", "int64", ("n",), "for each vertex, its 0-based index in the input file (-1 if a repair added it)"),
            Field("input_face_index", "int64", ("m",), "for each face, its 0-based index in the input file (-1 if hole filling added it)"),
            Field(
                "vertex_from_input",
                "int64",
                ("n_input",),
                "for each vertex of the input file, its index here, or -1 if it was removed; "
                "merged duplicates point to the kept copy",
            ),
            Field("transform", "float64", (4, 4), "homogeneous map from input coordinates to normalised ones"),
            Field("transform_inverse", "float64", (4, 4), "homogeneous map from normalised back to input coordinates"),
        ),
        attrs=(
            ("source_path", "the mesh file read"),
            ("source_sha256", "its checksum"),
            ("area", "surface area after normalisation"),
            ("C", "sqrt(4 / area): the factor that gives the cut mesh the area of the square [-1,1]^2"),
            ("scale", "the uniform scale of the normalisation"),
            ("repairs_json", "list of repairs applied, each {repair, count, detail}"),
            ("report_input_json", "topology report of the file as read"),
            ("report_json", "topology report of the result (closed, one component, genus 0)"),
            ("up_axis", "the input axis rotated onto +Y (intake.up_axis, with auto resolved to the longest side)"),
        ),
    )
)


_register(
    Layout(
        stage="evaluate",
        doc=(
            "One per pair and method. Errors are geodesic distances on the target divided by sqrt(area of the "
            "target) (the datasets' convention; heat-method geodesics). Rows are the dataset's ground-truth "
            "rows whose vertices survived intake. Bij is per source vertex, normalised by sqrt(area of the source)."
        ),
        fields=(
            Field("gt_source_vertex", "int64", ("k",), "ground-truth row: vertex of A (intake numbering)"),
            Field("gt_target_vertex", "int64", ("k",), "ground-truth row: vertex of B (intake numbering)"),
            Field("errors", "float64", ("k",), "direct error of each row"),
            Field("errors_sym", "float64", ("k",), "symmetry-tolerant error: min of direct and symmetric", True),
            Field("curve_thresholds", "float64", ("t",), "error thresholds of the cumulative curves"),
            Field("curve", "float64", ("t",), "fraction of rows with direct error <= threshold"),
            Field("curve_sym", "float64", ("t",), "the same for the symmetry-tolerant error", True),
            Field("bij_errors", "float64", ("n_a",), "distance of each vertex of A to its image after A->B->A"),
            Field("flipped", "bool", ("m_a",), "mapped faces of A whose orientation disagrees with B's surface"),
        ),
        attrs=(
            ("method", "which map was evaluated (nssm or a baseline)"),
            ("acc", "mean direct error"),
            ("acc_sym", "mean symmetry-tolerant error (NaN without a symmetric ground truth)"),
            ("bij", "mean of bij_errors"),
            ("inv", "fraction of flipped faces"),
            ("acc_shrec19_track", "shrec19 only: mean error in the track's own normalisation (vertex map, "
             "Dijkstra distance / per-pair diameter estimate; metrics.shrec19_track_errors)"),
            ("n_gt_rows", "ground-truth rows evaluated"),
            ("n_gt_rows_dropped", "rows dropped because intake removed one of their vertices"),
        ),
    )
)

_register(
    Layout(
        stage="baseline-zoomout",
        doc=(
            "One per pair and preset, both directions. ZoomOut (pyFM). `baseline-zoomout.h5` (method zoomout, preset "
            "readme): pyFM's README quick start, 30x30 fitted with the orientation term, ZoomOut to 100. "
            "`baseline-zoomout_paper.h5` (method zoomout_paper, preset paper): WKS-fitted 4x4 refined to 50x50."
        ),
        fields=DENSE_MAP_FIELDS,
        attrs=(("seconds_ab", "time of the A->B map"), ("seconds_ba", "time of the B->A map"),
               ("preset", "readme or paper (nssm.baselines.ZOOMOUT_PRESETS)"),
               ("configuration_json", "the preset's preprocess, fit and zoomout_refine arguments")),
    )
)

_register(
    Layout(
        stage="baseline-icp",
        doc=(
            "One per pair. Nearest neighbour after our alignment: A rotated about +Y by the align artifact's "
            "`yaw_deg_of_b` (B is A rotated by it), registered to B's vertices by rigid ICP (trimesh; rotation + "
            "translation, + a uniform scale with `scale`), then every vertex of A to its closest point on B and "
            "every vertex of B to its closest point on registered A."
        ),
        fields=DENSE_MAP_FIELDS + (
            Field("transform", "float64", (4, 4), "[registered A, 1] = transform @ [A, 1] (the alignment yaw included)"),
        ),
        attrs=(
            ("yaw_deg", "the alignment yaw applied first (0 with use_alignment false)"),
            ("shift", "the align artifact's shift"),
            ("scale", "uniform scale of the transform (1 without scale)"),
            ("cost", "ICP's final mean squared distance to the matched points"),
            ("distance_aligned", "mean distance of A's vertices to B's nearest vertex after the alignment alone"),
            ("distance_registered", "the same after ICP"),
        ),
    )
)

_register(
    Layout(
        stage="baseline-bim",
        doc=(
            "One per pair, only for datasets that ship BIM's dense maps (TOSCA non-isometric: "
            "`vtx_5k/maps/BIM.zip`). BIM's stored vertex maps `BIM/<src>_<tgt>.map` and `BIM/<tgt>_<src>.map`, "
            "translated from the mesh files' numbering to intake numbering, as dense maps onto vertices."
        ),
        fields=DENSE_MAP_FIELDS,
        attrs=(("src", "source shape"), ("tgt", "target shape"), ("members", "the archive members read")),
    )
)


_register(
    Layout(
        stage="render-views",
        doc=(
            "One per shape. Renders of the intake mesh rotated by `rotation[k]` (camera and lights fixed): the camera "
            "is at (0, 0, `camera_distance`) looking down -Z, +Y up, square images, vertical field of view `yfov_deg`. "
            "Grid view `k = i * n_roll + j` has `rotation = Rz(roll_j) @ Ry(yaw_i)`, yaw_i = 360 i / n_yaw deg, "
            "roll_j = -90 + 180 j / n_roll deg, so rotating a mesh by s yaw steps shifts the yaw index by s; "
            "elevation views (`roll_index` -1) follow with `Rx(elevation) @ Ry(yaw_i)`. Pixel (row r, column c) "
            "is the ray through image position (x, y) = (c + 0.5, r + 0.5), x right, y down; "
            "`nssm.render.lift_pixels` turns a pixel and `face_id` into (face, barycentrics) without ray casting. "
            "`rgb` and `face_id` come from the same exact ray hits, so rgb is black exactly where face_id is -1."
        ),
        fields=(
            Field("rgb", "uint8", ("v", "h", "w", 3),
                  "Lambertian grey under five point lights, gamma 1/2.2, each view rescaled to max 255; background 0"),
            Field("face_id", "int32", ("v", "h", "w"), "index of the face hit through each pixel centre, -1 = background"),
            Field("rotation", "float64", ("v", 3, 3), "mesh rotation of each view (world = camera frame)"),
            Field("yaw_index", "int64", ("v",), "yaw index i of each view"),
            Field("roll_index", "int64", ("v",), "roll index j of each view, -1 for elevation views"),
            Field("elevation_deg", "float64", ("v",), "elevation of each view in degrees (0 on the yaw x roll grid)"),
        ),
        attrs=(
            ("resolution", "image side h = w in pixels"),
            ("yfov_deg", "vertical field of view in degrees"),
            ("camera_distance", "camera distance from the origin"),
            ("n_yaw", "yaw steps of the grid"),
            ("n_roll", "roll steps of the grid"),
            ("lights", "`coloured` or `white`"),
            ("n_clipped_views", "views whose foreground touches the image border (0 = the shape is whole in every view)"),
        ),
    )
)


_register(
    Layout(
        stage="vit-features",
        doc=(
            "One per shape. Per-patch descriptors of every view of render-views, on a `gh x gw` grid of "
            "`patch_size`-pixel patches (row-major, patch (r, c) centred at pixel (c + 0.5, r + 0.5) * patch_size). "
            "Backend `embedded`: WKS + camera-frame normal + silhouette-relative position, foreground = the patch "
            "centre sees the mesh. Backend `dinov2`: attention keys, foreground decided per pair from the keys and "
            "`saliency` (joint PCA)."
        ),
        fields=(
            Field("match", "float16", ("v", "gh", "gw", "d"), "matching descriptors of every view"),
            Field("align", "float16", ("a", "gh", "gw", "d_align"), "alignment descriptors of the roll-0 view of each yaw"),
            Field("align_view", "int64", ("a",), "the view index of each row of `align` (one per yaw, in yaw order)"),
            Field("foreground", "bool", ("v", "gh", "gw"), "foreground patches (per shape)"),
            Field("saliency", "float32", ("v", "gh", "gw"), "CLS-attention saliency in [0,1] (embedded: coverage)"),
            Field("vertex_descriptor", "float32", ("n", "e"),
                  "per-vertex WKS, unit rows (both backends; what align's surface method compares)"),
        ),
        attrs=(
            ("backend", "embedded or dinov2 (what `auto` chose)"),
            ("foreground_rule", "coverage (per shape) or pca (per pair, the paper's rule)"),
            ("patch_size", "patch side in pixels"),
            ("grid_h, grid_w", "patch grid"),
            ("n_yaw, n_roll", "the render grid"),
        ),
    )
)

_register(
    Layout(
        stage="align",
        doc=(
            "One per pair. Rotation of B about +Y on the shared yaw grid: view i of A shows the same side as view "
            "(i + shift) mod n_yaw of B. Method `views`: the score of shift s is the sum over yaws of best-buddy counts "
            "between the roll-0 views. Method `surface`: best buddies of per-vertex [WKS, position, normal] with A "
            "turned by the yaw of s, then refined to a continuous yaw whose nearest grid step is the shift."
        ),
        fields=(Field("scores", "float64", ("n_yaw",), "score of every shift"),),
        attrs=(
            ("shift", "the chosen shift (ties: smallest rotation)"),
            ("yaw_deg_of_b", "B is A rotated by this angle about +Y"),
            ("margin", "best score / second best"),
            ("backend", "feature backend used"),
            ("method", "views, surface or none (align disabled)"),
            ("yaw_refined_deg", "surface method only: the refined continuous yaw of B relative to A"),
        ),
    )
)

_register(
    Layout(
        stage="lift-matches",
        doc=(
            "One per pair. Fuzzy matches: for each view pair (A view, B view shifted by the alignment), the union of "
            "cosine-similarity argmax A->B and B->A between foreground patches, lifted from the patch centres to "
            "surface points through the face-id buffers (both must hit). Points are (face, barycentric) on the "
            "intake meshes."
        ),
        fields=(
            Field("src_face", "int64", ("k",), "face of A"),
            Field("src_bary", "float64", ("k", 3), "barycentric coordinates on A"),
            Field("tgt_face", "int64", ("k",), "face of B"),
            Field("tgt_bary", "float64", ("k", 3), "barycentric coordinates on B"),
            Field("view", "int64", ("k",), "view of A the match comes from"),
            Field("similarity", "float32", ("k",), "cosine similarity of the two patches"),
            Field("mutual", "bool", ("k",), "the pair is a mutual nearest neighbour (found in both directions)"),
        ),
        attrs=(
            ("shift", "alignment shift used"),
            ("n_views", "views matched"),
            ("n_views_without_foreground", "views skipped because one side had no foreground"),
            ("matches_per_view", "mean matches per view"),
        ),
    )
)


_register(
    Layout(
        stage="cone-selection",
        doc=(
            "One per pair. Three corresponding cones: pairs of faces agreed on by maximum bipartite matching of the "
            "face x face count matrix in both directions, ranked by count, accepted greedily when their mean "
            "geodesic separation (heat method, / sqrt(area)) to every accepted cone is at least tau. Cone k is "
            "vertex `vertices_a[k]` on A and `vertices_b[k]` on B (the vertex of the matched face nearest its centroid)."
        ),
        fields=(
            Field("vertices_a", "int64", (3,), "cone vertices on A"),
            Field("vertices_b", "int64", (3,), "cone vertices on B"),
            Field("faces_a", "int64", (3,), "the matched faces of A they come from"),
            Field("faces_b", "int64", (3,), "the matched faces of B"),
            Field("counts", "int64", (3,), "number of fuzzy matches between the two faces"),
            Field("separation", "float64", (3, 3), "mean of the two shapes' normalised geodesic distances"),
            Field("separation_a", "float64", (3, 3), "on A"),
            Field("separation_b", "float64", (3, 3), "on B"),
        ),
        attrs=(
            ("centre", "index of the cone that becomes the centre of the cut"),
            ("tau", "separation threshold finally used"),
            ("tau_requested", "configured threshold"),
            ("tau_lowered", "whether tau had to be lowered"),
            ("n_candidates", "agreed candidate pairs"),
        ),
    )
)

_register(
    Layout(
        stage="cut-slim",
        doc=(
            "One per pair and side (`cut-slim-A.h5`, `cut-slim-B.h5`). The mesh cut through the cones into a disk "
            "(face order kept: face i is face i of the intake mesh) and its flip-free seamless parameterisation "
            "onto [-1,1]^2: cone0 at (-1,1), cone1 at (1,-1), the centre at (1,1) and (-1,-1); top <-> left glued by "
            "rotation about (-1,1), right <-> bottom about (1,-1). `uv[twins[:,1]] = R(twin_angle)(uv[twins[:,0]] - "
            "twin_pivot) + twin_pivot`."
        ),
        fields=(
            Field("uv", "float64", ("n_cut", 2), "parameter of each cut vertex"),
            Field("xyz", "float64", ("n_cut", 3), "3D position, scaled by C = sqrt(4/area) (area 4)"),
            Field("faces", "int64", ("m", 3), "faces in cut-vertex ids, in intake face order"),
            Field("vertex_origin", "int64", ("n_cut",), "intake vertex of each cut vertex"),
            Field("boundary", "int64", ("b",), "boundary loop, counter-clockwise"),
            Field("corners", "int64", (4,), "cut vertices at (-1,1), (1,1), (1,-1), (-1,-1)"),
            Field("twins", "int64", ("t", 2), "boundary copies of the same vertex"),
            Field("twin_pivot", "float64", ("t", 2), "rotation centre relating each twin pair"),
            Field("twin_angle", "float64", ("t",), "rotation angle (radians)"),
        ),
        attrs=(
            ("side", "A or B"),
            ("C", "the scale sqrt(4/area) applied to xyz"),
            ("n_flipped", "flipped UV triangles (always 0: the stage refuses otherwise)"),
            ("fallback", "SLIM was replaced by the Tutte layout"),
            ("report_json", "checks and distortion statistics (area, conformal), SLIM energy per iteration"),
        ),
    )
)


for _side in ("A", "B"):
    _register(
        Layout(
            stage=f"overfit-f{_side}",
            doc=(
                f"One per pair (`overfit-f{_side}.h5`, only with `distill_map.surface: neural`). The neural surface "
                f"f_{_side}: [-1,1]^2 -> {_side}, a residual MLP overfitted to cut-slim-{_side}'s layout (position, "
                "normal and seam-twin losses), its loss curves and its fidelity. Distances are in units of "
                "sqrt(area) (xyz of cut-slim has area 4)."
            ),
            fields=(
                Field("weights", "float32", ("p",), "parameters of f, flattened in module order"),
                Field("loss_position", "float64", ("it",), "squared position error per iteration"),
                Field("loss_normal", "float64", ("it",), "squared normal error per iteration"),
                Field("loss_seam", "float64", ("it",), "squared seam-twin error per iteration"),
                Field("loss_total", "float64", ("it",), "weighted total per iteration"),
                Field("check_error", "float64", ("c",), "validation position error at each check"),
                Field("check_iteration", "int64", ("c",), "iteration of each check"),
            ),
            attrs=(
                ("side", "A or B"),
                ("config_json", "NeuralSurfaceConfig, to rebuild f from weights"),
                ("fidelity_json", "position / surface / normal / seam errors (mean, max) of the trained f"),
                ("iterations", "iterations run"),
                ("stopped_early", "the validation error reached early_stop_error"),
            ),
        )
    )


# what distill-map and refine-map report of the map they extract (nssm.distill.extract_maps)
MAP_STAT_ATTRS = (
    ("n_flipped", "mapped triangles of A with negative area in the square"),
    ("n_overlap", "vertices of B covered by more than one mapped triangle"),
    ("n_unlocated", "vertices of B in no mapped triangle (nearest used)"),
)


def loss_fields(optional: bool) -> tuple[Field, ...]:
    """The per-iteration loss curves of a distillation (distill-map, refine-map)."""
    terms = (("matches", "L1 match term"), ("fold", "fold / injectivity term"), ("cones", "cone term"),
             ("seamless", "seamless boundary term"), ("smooth", "Jacobian smoothness term"),
             ("total", "weighted total"))
    return tuple(Field(f"loss_{name}", "float64", ("it",), doc, optional=optional) for name, doc in terms)


_register(
    Layout(
        stage="distill-map",
        doc=(
            "One per pair. The seamless map h of the square, distilled from the fuzzy matches against B's exact "
            "piecewise-linear parameterisation (surface: pl) or B's neural surface (surface: neural, attr `surface`), "
            "and the final dense maps (always through the exact layouts): A -> B is P_B o h o P_A^-1 "
            "(each vertex of A through h, warped into the square, located in B's layout); B -> A pulls B's vertices "
            "back through A's mapped triangles. Loss curves are per iteration (unweighted terms; total weighted)."
        ),
        fields=DENSE_MAP_FIELDS + (
            *loss_fields(optional=False),
            Field("remaining_matches", "bool", ("k",), "matches kept after the outlier drops"),
            Field("mapped_uv_a", "float64", ("n_cut_a", 2), "h of every cut vertex of A (before the warp)"),
            Field("h_weights", "float32", ("p",), "parameters of h, flattened in module order"),
        ),
        attrs=(
            *MAP_STAT_ATTRS,
            ("iterations", "iterations run"),
            ("h_config_json", "MapNet configuration, to rebuild h from h_weights"),
        ),
    )
)

_register(
    Layout(
        stage="refine-map",
        doc=(
            "One per pair. ZoomOut (pyFM) started from distill-map's dense maps, checked per direction without ground "
            "truth (3D inversions, displacement from our map; nssm.refine), then h distilled again from distill-map's "
            "weights with the accepted refined vertex correspondences as matches; the final dense maps as in "
            "distill-map. Where both directions are rejected, distill-map's maps are copied (attr `refined` false)."
        ),
        fields=DENSE_MAP_FIELDS + (
            Field("zoomout_vertex_ab", "int64", ("n_a",), "ZoomOut's vertex map A -> B (our map's nearest vertex if rejected)"),
            Field("zoomout_vertex_ba", "int64", ("n_b",), "ZoomOut's vertex map B -> A (likewise)"),
            *loss_fields(optional=True),  # of the second distillation; absent when nothing was refined
            Field("mapped_uv_a", "float64", ("n_cut_a", 2), "h of every cut vertex of A (before the warp)"),
            Field("h_weights", "float32", ("p",), "parameters of the final h, flattened in module order"),
        ),
        attrs=(
            ("refined", "true when at least one direction was accepted and h was distilled again"),
            ("accepted_ab", "the A -> B refinement passed the check"),
            ("accepted_ba", "the B -> A refinement passed the check"),
            ("reason_ab", "why (accepted, or what failed)"),
            ("reason_ba", "why"),
            ("inv_ab_before", "3D inversion fraction of distill-map's A -> B map"),
            ("inv_ab_after", "the same for ZoomOut's vertex map"),
            ("displacement_ab", "mean distance between the two A -> B images, / sqrt(area(B))"),
            *MAP_STAT_ATTRS,
            ("iterations", "iterations of the second distillation (0 when not refined)"),
            ("n_refined_matches", "matches it was distilled from"),
            ("zoomout_seconds", "seconds of the spectral part"),
            ("h_config_json", "MapNet configuration, to rebuild h from h_weights"),
        ),
    )
)


def markdown() -> str:
    """The artifact documentation, generated from :data:`LAYOUTS`."""
    lines = [
        "# Artifact layouts",
        "",
        "<!-- Generated by `python -m nssm.layouts > docs/artifacts.md`; tests/test_artifact.py checks it. -->",
        "",
        f"Layout version: {LAYOUT_VERSION}. Every artifact is one HDF5 file with the datasets below and these",
        "provenance attributes on the root: `nssm_stage`, `nssm_layout_version`, `nssm_version`,",
        "`code_fingerprint` (hash of the stage script and the library modules it imports), `params_json`",
        "(the stage's resolved parameters), `inputs_json` (path and sha256 of each input), `seed` (-1 if none),",
        "`wall_seconds`, `peak_rss_mb`, `created_utc`, `argv_json`, `hostname`, and `nssm_complete` (set last;",
        "a file without it is incomplete and is refused).",
        "",
    ]
    for stage in STAGES + BASELINE_STAGES:
        lines.append(f"## {stage}")
        lines.append("")
        layout = LAYOUTS.get(stage)
        if layout is None:
            lines += ["Not implemented yet: the stage exits with an error and writes no artifact.", ""]
            continue
        lines += [layout.doc, "", "| dataset | dtype | shape | meaning |", "|---|---|---|---|"]
        for f in layout.fields:
            shape = "(" + ", ".join(str(d) for d in f.shape) + ("," if len(f.shape) == 1 else "") + ")"
            opt = " (optional)" if f.optional else ""
            lines.append(f"| `{f.name}` | {f.dtype} | {shape} | {f.doc}{opt} |")
        if layout.attrs:
            lines += ["", "| attribute | meaning |", "|---|---|"]
            lines += [f"| `{name}` | {doc} |" for name, doc in layout.attrs]
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(), end="")
