$schema: "http://json-schema.org/draft-07/schema#"
description: >
  Configuration of the nssm workflow. Every key has a type, a default and a description;
  unknown keys are errors (additionalProperties: false), so a typo is reported by name.
  One object per stage; the stage scripts expose the same keys as command-line flags
  (`python stages/<stage>.py --help`).
type: object
additionalProperties: false
definitions:
  dataset:
    type: object
    additionalProperties: false
    required: [adapter, root, pairs]
    properties:
      adapter:
        type: string
        enum: [toy, faust_r, shrec07, shrec19, tosca_noniso, files]
        description: Which dataset layout the files follow (mesh file names and ground-truth format).
      root:
        type: string
        description: Folder of the dataset, absolute or relative to the workflow folder.
      pairs:
        type: string
        description: >
          Pair list: one pair per line, source and target shape names separated by a tab,
          spaces or a comma (the formats of the bundled lists). Relative to the workflow folder.
      limit:
        type: integer
        minimum: 0
        default: 0
        description: Use only the first N pairs of the list (0 = all); handy for a quick batch.
      overrides:
        type: object
        default: {}
        description: >
          Per-dataset parameter overrides, keyed by stage section (e.g. {intake: {close_holes_max_edges: 64}}).
          They are merged over the global section and validated against it.
properties:
  run:
    type: string
    default: toy
    description: >
      Comma-separated names of the datasets (keys of `datasets`) whose pairs `rule all` computes.
      Switch to the FAUST dev pairs with `--config run=faust_r`.
  results:
    type: string
    default: results
    description: Folder for all outputs; results/<dataset>/shapes/<shape>/ and results/<dataset>/pairs/<src>/<tgt>/.
  device:
    type: string
    pattern: "^(auto|cpu|cuda(:[0-9]+)?)$"
    default: auto
    description: >
      Where the training loops (overfit, distill-map, refine-map's second distillation) and the dinov2
      backend compute: auto (a CUDA GPU where torch, or for dinov2 onnxruntime, sees one; else the CPU), cpu,
      cuda or cuda:N. Not a stage parameter: like the thread count it changes results only in the last bits,
      so switching it reruns nothing; the artifacts of the trained networks record where they ran (attr
      `device`). `cuda` without a GPU is an error that says so.
  baselines:
    type: array
    items: {type: string, enum: [zoomout, zoomout_unit, zoomout_paper, icp, bim]}
    default: [zoomout, zoomout_unit, zoomout_paper, icp, bim]
    description: >
      Baselines computed and evaluated beside nssm by `rule all`, `rule baselines`, `bench` and `report`:
      zoomout (ZoomOut from pyFM as its README's quick start runs it: 30x30 with the orientation term, ZoomOut
      to 100), zoomout_unit (the same on both shapes scaled to unit area, as pyFM's examples load meshes; stronger
      where the two areas differ, e.g. TOSCA's gorillas and people), zoomout_paper (ZoomOut as the NSSM paper ran it: 4x4, no orientation term, to 50), icp (nearest neighbour after our alignment and rigid ICP), bim (Blended
      Intrinsic Maps from the results stored with a dataset; only where the dataset ships them, i.e.
      tosca_noniso's dense maps, scored like the others, and shrec07's per-landmark errors, shown in the
      report; skipped for the other datasets). Their maps are scored by the same evaluate stage.
  datasets:
    type: object
    default: {}
    description: Named datasets, each an adapter, a root folder and a pair list.
    additionalProperties:
      $ref: "#/definitions/dataset"
  resources:
    type: object
    default: {}
    description: >
      Per-rule overrides of the measured requests in workflow/resources.yaml (table in docs/resources.md):
      threads, mem_mb (MB) and runtime (minutes), e.g. {distill_map: {mem_mb: 4000, runtime: 60}}. Also
      allowed per dataset under datasets.<name>.overrides.resources (mem_mb and runtime). Memory and
      time are multiplied by the attempt on retries; a profile's set-threads / set-resources take
      precedence over all of these.
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        threads: {type: integer, minimum: 1, description: threads (also passed to the stage as --threads)}
        mem_mb: {type: integer, minimum: 1, description: memory in MB}
        runtime: {type: integer, minimum: 1, description: wall time in minutes}

  intake:
    type: object
    additionalProperties: false
    default: {}
    description: Mesh intake (per shape) - validation, safe repairs, normalisation.
    properties:
      merge_tolerance:
        type: number
        minimum: 0
        default: 1.0e-10
        description: Vertices closer than this (relative to the bounding-box diagonal) are merged; 0 merges exact duplicates only.
      degenerate_area_tolerance:
        type: number
        minimum: 0
        default: 1.0e-14
        description: Faces with area below this (relative to the squared bounding-box diagonal) are dropped as degenerate.
      close_holes_max_edges:
        type: integer
        minimum: 0
        default: 0
        description: >
          Close boundary loops of at most this many edges with pymeshlab (recorded as a repair);
          0 closes nothing, and any hole is refused.
      keep_largest_component:
        type: boolean
        default: false
        description: Keep only the largest connected component (recorded) instead of refusing a mesh with several.
      split_non_manifold_vertices:
        type: boolean
        default: true
        description: >
          Give each fan of faces around a non-manifold vertex (sheets touching at a point) its own copy of the
          vertex (recorded) instead of refusing the mesh; genus and holes are checked afterwards as always.
      fix_orientation:
        type: boolean
        default: true
        description: Make face orientation consistent and outward (recorded) instead of refusing an inconsistently oriented mesh.
      up_axis:
        type: string
        enum: ["+Y", "-Y", "+X", "-X", "+Z", "-Z", "auto", "match"]
        default: "+Y"
        description: >
          The input's up axis; intake rotates it onto +Y (renders and alignment assume upright shapes
          turned about the up axis). auto takes each shape's longest bounding-box side, positive way
          (right for standing figures; recorded in the intake artifact as up_axis). match orients
          shapes of arbitrary orientation to each other: the first shape of each connected group of
          the pair list takes auto, and every other shape takes the signed axis that fits the shape it
          is first paired with (its reference, reached from the first one through the pairs) best by
          align's surface criterion (up_axis_rule, up_axis_reference and the scores per axis are recorded).
          A shape whose reference is refused by intake is not run either (its intake needs the
          reference's). A configured axis much shorter than the longest side gets a warning in the
          intake log. The bundled datasets set theirs from the data (bench/results/up_match_*.md, tilt
          of the ground truth's rigid fit): faust_r +Y; shrec07 match (orientations vary within
          classes: auto tilts 6 of the 15 genus-0 pairs by 84-180 degrees, match none by more than 30);
          shrec19 auto (match picks the same axes on all 26 pairs); tosca_noniso +Z (match chains
          through gorillas, cats and humans that WKS does not relate: 62 of 95 pairs tilted, +Z 19).
      decimate_to:
        type: integer
        minimum: 0
        default: 0
        description: >
          0: never. N: a mesh with more than N faces after repair is decimated to N faces by quadric edge collapse
          (pymeshlab; topology kept, vertices left at their input positions), recorded as the repair "decimate". The
          maps, ground truth and export stay in the input file's numbering: an input vertex the collapse removed stands
          for its nearest kept vertex, and exported images are projected onto the input surface. 20000-50000 keeps a
          shape's stages within a few minutes (intake warns above 200000 faces).
      up_match_samples:
        type: integer
        minimum: 10
        default: 1500
        description: >
          up_axis match: farthest-point samples of each shape the six axes are scored on (as align.surface_samples).
      upright:
        type: string
        enum: ["auto", "pose", "off"]
        default: "auto"
        description: >
          After up_axis, stand up a person who lies or leans: MediaPipe's pose model (as vit_features.landmarks)
          runs on upright_n_yaw views of the normalised shape, and where the body's axis (from the mean of its hip,
          knee and foot landmarks to that of its head and shoulder ones) is tilted more than upright_min_tilt_deg
          from +Y, the shape is turned by the least rotation that stands it up (recorded: upright_turned,
          upright_axis_json, upright_tilt_deg). A shape the model does not see as a person (vit_features'
          person gate) is left as it is. pose: required (a clear error without the model), off: never,
          auto: pose where the model and ai-edge-litert are installed (make setup), else off with a warning.
          Why: renders, alignment and matching compare the two shapes view by view about +Y, and no yaw
          relates a woman lying on the floor to a standing gorilla (TOSCA's woman_06, 09 and 10: body axes
          64-84 degrees from up under the dataset's +Z, the other 21 TOSCA shapes at most 34; no shape of the FAUST,
          SHREC'19 and SHREC'07 dev lists is turned; bench/results/upright_<dataset>.md). About 1.5 s a shape.
      upright_min_tilt_deg:
        type: number
        minimum: 0
        maximum: 180
        default: 45
        description: >
          upright: the body's tilt from +Y (degrees) above which the shape is turned; below it nothing changes.
      upright_min_landmarks:
        type: integer
        minimum: 0
        default: 10
        description: >
          upright: the body's axis is read only where the model finds at least this many usable landmarks, two or
          more of them at each end (head and shoulders; hips, knees and feet). A toy creature laid on its side
          passes the person gate with 3 or 4 (at most one at the head); TOSCA's lying women have 12-16, the FAUST and SHREC'19
          people probed (20 and 11) 18-21. Standing shapes with fewer (TOSCA's gorilla_02: 8) are left as they are.
      upright_n_yaw:
        type: integer
        minimum: 1
        default: 8
        description: >
          upright: views around +Y the pose model reads (roll 0, each crop also turned by quarter turns).
      upright_model_path:
        type: string
        default: "models/pose_landmark_full.tflite"
        description: >
          upright: BlazePose's landmark model (as vit_features.landmark_model_path); relative to the workflow folder.

  render_views:
    type: object
    additionalProperties: false
    default: {}
    description: Offscreen renders of each shape on a yaw x roll grid (per shape).
    properties:
      n_yaw:
        type: integer
        minimum: 1
        default: 20
        description: Views around the up axis (yaw step 360/n_yaw degrees); alignment uses the same grid.
      n_roll:
        type: integer
        minimum: 1
        default: 10
        description: Rotations about the camera axis, evenly spaced in [-90, 90) degrees.
      elevations_deg:
        type: array
        items: {type: number}
        default: []
        description: Extension beyond the paper - extra camera elevations (degrees) rendered at roll 0.
      resolution:
        type: integer
        minimum: 64
        maximum: 1344
        default: 448
        description: Image side in pixels.
      lights:
        type: string
        enum: [coloured, white]
        default: coloured
        description: The paper's red/blue/green/yellow/white point lights, or all white (for textured input).
      camera_distance:
        type: number
        exclusiveMinimum: 0
        default: 15.0
        description: Camera distance from the origin (upstream 15).
      yfov_deg:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 180
        default: 7.0
        description: >-
          Vertical field of view in degrees. 7.0 fits the bounding sphere of a unit bounding box (radius 0.87,
          reached under roll) at distance 15 with a 5 % margin, so the whole shape is visible in every view as the
          paper requires; upstream's 4.5 shows only 0.59 from the centre and cuts shapes off. Views whose
          foreground touches the image border are counted and logged.
      shadows:
        type: boolean
        default: true
        description: >-
          Hard shadows from the point lights (occlusion rays), as the paper's Mitsuba renders have; false gives
          pure local Lambert shading.

  vit_features:
    type: object
    additionalProperties: false
    default: {}
    description: Per-patch descriptors of every view (per shape).
    properties:
      backend:
        type: string
        enum: [auto, dinov2, embedded]
        default: auto
        description: dinov2 (ONNX file needed), embedded (no weights), or auto (dinov2 if onnx_path exists, else embedded).
      onnx_path:
        type: string
        default: models/dinov2_vits14.onnx
        description: The ONNX file written by scripts/export_dinov2_onnx.py; relative to the workflow folder.
      patch_size:
        type: integer
        minimum: 1
        default: 14
        description: Patch side in pixels (DINOv2 uses 14).
      match_block:
        type: integer
        minimum: 0
        default: 9
        description: Transformer block whose attention keys are the matching descriptors.
      align_block:
        type: integer
        minimum: 0
        default: 11
        description: Transformer block whose keys are used for alignment.
      saliency_threshold:
        type: number
        default: 0.05
        description: CLS-attention saliency (after min-max) above which a patch is foreground.
      embedded_n_eigenpairs:
        type: integer
        minimum: 2
        default: 100
        description: Laplacian eigenpairs for the embedded backend's spectral descriptors.
      embedded_n_descriptors:
        type: integer
        minimum: 1
        default: 64
        description: Number of spectral (WKS) energies of the embedded backend.
      embedded_normal_weight:
        type: number
        minimum: 0
        default: 0.5
        description: Weight of the camera-frame surface normal in the embedded descriptor (the coloured lights' cue).
      embedded_position_weight:
        type: number
        minimum: 0
        default: 1.0
        description: Weight of the silhouette-relative image position in the embedded descriptor.
      landmarks:
        type: string
        enum: [auto, pose, "off"]
        default: auto
        description: >-
          Body landmarks from the rendered views by MediaPipe's pose landmark model (nssm.views.pose; both backends):
          shoulders, elbows, wrists, hips, knees, ankles, feet and face, left told from right. pose: required (a clear
          error without the model), off: none, auto: pose when landmark_model_path exists and ai-edge-litert is
          installed (make setup fetches both), else off with a warning.
      landmark_model_path:
        type: string
        default: models/pose_landmark_full.tflite
        description: BlazePose's landmark model, extracted by scripts/fetch_pose_model.py from PyPI's mediapipe wheel; relative to the workflow folder.
      landmark_max_roll_deg:
        type: number
        minimum: 0
        default: 18
        description: The pose model runs on the yaw x roll grid's views whose roll is within this of upright (it is trained on upright people).
      landmark_min_score:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: A view counts when the model's pose presence score is at least this.
      landmark_min_median_score:
        type: number
        minimum: 0
        maximum: 1
        default: 0.9
        description: >-
          The shape counts as a person, and its landmarks may be used, when the median pose score over the views run is at
          least this (0.97-1.0 on FAUST's and TOSCA's humans and gorillas, at most 0.74 on the SHREC'07 classes and toy
          creatures tried; nssm.views.pose.shape_landmarks).
      landmark_min_visibility:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: A landmark is lifted from a view only where the model calls it visible with at least this probability (an occluded one would land on the wrong surface).
      landmark_agree_radius:
        type: number
        exclusiveMinimum: 0
        default: 0.1
        description: Radius (sqrt(area) units) within which a landmark's lifts agree with their medoid; the agreeing weight share is its confidence.
      landmark_min_confidence:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: Landmarks below this confidence are not used (recorded as landmark_usable false).
      landmark_turns:
        type: boolean
        default: true
        description: >-
          Run the pose model also on every view's crop turned by 90, 180 and 270 degrees, keep per view the turn whose
          landmarks agree best with the other views', and use that where it gives more usable landmarks than the upright
          crops (a person lying down lies across every view: TOSCA's woman_06 gets 0 usable upright, 9 turned;
          nssm.views.pose.shape_landmarks). About 4 s more per shape.
      landmark_wide_margin:
        type: number
        minimum: 0
        default: 2.0
        description: >-
          0: off. Else a shape left with fewer than three usable landmarks is read again with crops this many times its
          silhouette's bounding square (1.25 otherwise), turned too with landmark_turns, and that result is used where it
          gives at least landmark_wide_min_usable usable landmarks and more than before (TOSCA's gorilla_04, sitting with
          its hands over its head: median pose score 0.27 -> 1.0, 0 -> 8 landmarks usable, all within 0.1 sqrt(area) of
          their ground-truth places). Recorded as landmark_crop_margin.
      landmark_wide_min_usable:
        type: integer
        minimum: 1
        default: 6
        description: >-
          The wide crops' result counts only with this many usable landmarks: on SHREC'07's non-human shapes they make a
          hand a person with 5 usable landmarks and two fish with 3 and 2.
      landmark_side_check:
        type: boolean
        default: true
        description: >-
          A foot or hand landmark more than 0.3 sqrt(area) along the surface from its siblings of the same side (ankle,
          heel, foot tip; wrist, index finger) and within half that of the other side's is not used (in the wrist/index
          pair both are dropped): the model named it for the other limb (nssm.views.pose.crossed_landmarks; TOSCA's
          woman_06 and man_04). Recorded as landmark_crossed_json.
      landmark_sigma:
        type: number
        exclusiveMinimum: 0
        default: 0.15
        description: Width (sqrt(area) units) of the Gaussian of the geodesic distance to a landmark that the proximity descriptor holds.

  align:
    type: object
    additionalProperties: false
    default: {}
    description: Rotation of B about +Y on the render yaw grid (per pair).
    properties:
      enabled:
        type: boolean
        default: true
        description: If false, the pair is taken as co-aligned (shift 0) and no matching is done.
      method:
        type: string
        enum: [auto, views, surface]
        default: auto
        description: >-
          views: the paper's view strings (best buddies between the roll-0 views of A and B, summed per shift).
          surface: best buddies of per-vertex [WKS, position, normal] on the two surfaces with A turned by each
          grid yaw, the best candidates refined to a continuous yaw whose nearest grid step becomes the shift
          (much better with the embedded backend, whose intrinsic view descriptors cannot tell front from back;
          bench/results/faust_r_views_layouts.md). auto: surface for the embedded backend, views for dinov2.
      surface_position_weight:
        type: number
        exclusiveMinimum: 0
        default: 0.5
        description: Weight of the 3D position (intake coordinates, about the area centroid) against the unit WKS row in the surface method.
      surface_normal_weight:
        type: number
        minimum: 0
        default: 1.0
        description: >-
          Weight of the unit vertex normal in the surface method (0 drops it; it tells front from back on thin parts).
          Swept on the 97 FAUST dev pairs (0.25 / 0.5 / 1.0 / 1.5 at position weight 0.5): 1.0 recovered the most
          rigidly related pairs exactly (66 of 69).
      surface_samples:
        type: integer
        minimum: 10
        default: 1500
        description: Vertices per shape (farthest-point samples) the surface method compares; cost grows with its square.
      surface_refine_candidates:
        type: integer
        minimum: 0
        default: 3
        description: How many of the best grid shifts are refined to a continuous yaw (0 keeps the best grid shift).
      surface_landmark_weight:
        type: number
        minimum: 0
        default: 1.0
        description: >-
          Weight of the body-landmark proximity block (unit rows, vit-features' vertex_landmark, the landmarks usable on
          both shapes) appended to the WKS rows in the surface method; 0 (or no shared landmark) leaves WKS alone.

  lift_matches:
    type: object
    additionalProperties: false
    default: {}
    description: Fuzzy 3D matches from per-view patch matching (per pair).
    properties:
      foreground_only:
        type: boolean
        default: true
        description: Match only foreground patches (the paper's rule).
      landmark_weight:
        type: number
        minimum: 0
        default: 1.0
        description: >-
          Weight of the body-landmark proximity block (unit rows, vit-features' patch_landmark, the landmarks usable on
          both shapes) appended to every patch descriptor; 0 (or no shared landmark) matches on the backend's descriptors alone.

  cone_selection:
    type: object
    additionalProperties: false
    default: {}
    description: Three corresponding cones from the fuzzy matches (per pair).
    properties:
      n_cones:
        type: integer
        enum: [3]
        default: 3
        description: Number of cones (3 for the sphere orbifold).
      tau:
        type: number
        exclusiveMinimum: 0
        default: 0.3
        description: Minimum mean geodesic separation of cones, in units of sqrt(area).
      tau_step:
        type: number
        exclusiveMinimum: 0
        default: 0.05
        description: Step by which tau is lowered when fewer than 3 separated candidates exist.
      tau_min:
        type: number
        exclusiveMinimum: 0
        default: 0.05
        description: Lowest tau tried before giving up.
      layout_check:
        type: boolean
        default: true
        description: >
          Check that both shapes' shortest-path cuts through the chosen cones give a flip-free Tutte start
          (what cut-slim needs; 10 stretch reweightings, cut_slim's default). Where the cones ranked by
          match count fail, the candidates are ranked by eccentricity on A instead (tips of protrusions
          first), and the artifact's `selection` says so. SHREC'07 45 -> 44 (glasses): every well
          separated triple among the 15 best-counted candidates crushes A's temples; the eccentric one
          passes on both shapes. About one Tutte solve per shape (1-3 s on 10k faces) when the check passes.
      landmark_tau:
        type: number
        exclusiveMinimum: 0
        default: 0.5
        description: >
          Where at least three usable landmarks are found, the separation they are first tried at (tau is the
          fuzzy matches'), lowered by tau_step down to landmark_tau_min: far apart landmarks before confident ones.
          Taken greedily by confidence at 0.3, three legs-only triples (ankle, knee, heel) gave FAUST rows 5, 8 and 18
          0.0243, 0.0201 and 0.0233; at 0.5 a wrist or an elbow replaces one: 0.0193, 0.0197, 0.0184. TOSCA's 16 pairs
          whose cones change: tuning half 0.123 -> 0.076 (8_gorilla_02 -> 8_woman_09 0.404 -> 0.077), held-out half
          0.071 -> 0.076; all 89 rows 0.084 -> 0.080 (bench/results/quality_tosca_noniso_89rows_landmark_tau.md).
          SHREC'07: no pair changes. SHREC'19 keeps 0.3 (its dataset override in config.yaml): its tuning rows 8 and
          10 gave 0.101 (165 flipped triangles) and 0.066 at 0.5, 0.056 and 0.063 at 0.3
          (bench/results/quality_shrec19_rows8_10_tau03.md).
      landmark_tau_min:
        type: number
        exclusiveMinimum: 0
        default: 0.2
        description: >
          Where no three usable landmarks lie tau apart, tau is lowered by tau_step for them down to this before the
          cones are taken from the fuzzy matches instead (TOSCA's woman_06, lying with hands and feet together, keeps
          ear, knee and ankle, 0.23-0.25 apart; the matches' cones lay 0.11-0.62 sqrt(area) off).
      landmark_cones:
        type: boolean
        default: true
        description: >
          Where at least three body landmarks are usable on both shapes (vit-features, landmarks: pose), the cones
          are three of them: ranked by confidence (the lower of the two shapes'), accepted greedily at tau (lowered down to landmark_tau_min),
          and kept when they pass layout_check; else, or when false, the cones come from the fuzzy matches.
          A landmark where the body touches itself on either shape (a surface point within 0.04 sqrt(area) in
          space but 4 times as far along the surface: clasped hands, whose lift may land on the other hand) is
          never a cone.
          The stage then reads both vit-features artifacts, and its `selection` says landmarks and
          `cone_landmarks_json` which. Distill-map pins each cone of A onto its cone of B, and on TOSCA's
          gorilla -> human pairs the landmarks lie 0.01-0.16 sqrt(area) from their ground-truth images where the
          best-counted match faces lie 0.03-0.41.
      landmark_fill:
        type: boolean
        default: true
        description: >
          Where only one or two landmarks can be cones (landmark_cones: the others are not found on both shapes,
          or touch another part), they are still cones, and the fuzzy matches' best-counted candidates fill the
          rest (the same greedy, tau lowered down to tau_min; kept when they pass layout_check; `selection`
          landmarks+count). False: all three come from the matches then. TOSCA's gorilla_04 holds its hands on
          its head, so only its ankles remain against man_04 and woman_05: with three match cones their maps
          scored 0.243 and 0.226, with the ankles and one match cone 0.131 and 0.157; against woman_06 only its
          right elbow remains, 0.271 -> 0.282 (bench/results/quality_tosca_noniso_landmark_fill.md).

  cut_slim:
    type: object
    additionalProperties: false
    default: {}
    description: Cut through the cones and seamless SLIM parameterisation onto [-1,1]^2 (per pair, for A and for B).
    properties:
      tutte_reweight_iterations:
        type: integer
        minimum: 0
        default: 10
        description: >
          Stretch reweightings of the Tutte start (each a flip-free convex-combination solve). Uniform Tutte
          crushes limbs far from the cut below double precision (7 of 16 FAUST sides failed); 2-3 reweightings
          recover them. 0 gives the uniform Tutte start.
      slim_max_iterations:
        type: integer
        minimum: 0
        default: 150
        description: >
          Most SLIM iterations (symmetric Dirichlet) after the Tutte initialisation; SLIM stops earlier when
          the energy falls by less than slim_rel_tol per iteration (mean over 10). 0 keeps the Tutte layout.
      slim_rel_tol:
        type: number
        exclusiveMinimum: 0
        default: 3.0e-3
        description: Relative energy decrease per iteration below which SLIM stops.
      slim_soft_p:
        type: number
        exclusiveMinimum: 0
        default: 1.0e+8
        description: >
          SLIM's soft weight holding the boundary on the square (libigl has no hard constraint; the boundary is
          snapped back afterwards, and 1e8 keeps the drift near 1e-7 so the snap flips nothing).
      guide_b:
        type: string
        enum: [matches, none]
        default: matches
        description: >
          How B's cut paths are chosen. `matches` (the default): shortest paths under edge costs that are
          cheaper near the images of A's cut paths under the fuzzy matches, so both cuts run over the same part
          of the body (where the guided cut cannot be laid out, the shortest-path one is used and the artifact
          says so); refine-map's relayout of B then follows the refined correspondences' images of A's cut.
          `none` (the paper's): shortest paths between B's cones, independently of A. On some pairs B's own cut
          stalls the distillation: FAUST tr_reg_007 -> tr_reg_008 distils to 0.290 with it and to 0.086 with
          the guided one (bench/results/cut_guide_faust_r.md). The final map, with refine_map.untangle too
          (bench/results/quality_*.md against quality_*_shortest_cut.md): FAUST rows 0-11 0.031 -> 0.022
          (tune half 0.020 -> 0.021, held-out half 0.042 -> 0.022), TOSCA's 4 pairs 0.292 -> 0.254 (tune
          0.223 -> 0.174, held out 0.362 -> 0.334), SHREC'19 16 -> 1 0.027 -> 0.027.
      guide_select_radius:
        type: number
        exclusiveMinimum: 0
        default: 0.02
        description: Matches whose source lies within this distance of one of A's cut paths (units of sqrt(area) of A) guide B's path.
      guide_tube_radius:
        type: number
        exclusiveMinimum: 0
        default: 0.05
        description: B's edges get cheaper within this distance of the guide points (units of sqrt(area) of B).
      guide_floor:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.05
        description: Cost factor of an edge of B right at the guide points (1 = no guidance); it grows quadratically to 1 at guide_tube_radius.
      guide_neighbours:
        type: integer
        minimum: 1
        default: 5
        description: >
          The distance of an edge to the guide is that of its guide_neighbours-th nearest guide point, so that a
          few stray matches do not open a cheap corridor across the body.

  overfit:
    type: object
    additionalProperties: false
    default: {}
    description: Neural surfaces f_A, f_B fitted to the parameterisations (per pair, stages overfit-fA and overfit-fB).
    properties:
      hidden:
        type: integer
        minimum: 8
        default: 64
        description: Width of the residual MLP (upstream 256; the feature grid carries the detail).
      blocks:
        type: integer
        minimum: 1
        default: 2
        description: Residual blocks (upstream 8).
      iterations:
        type: integer
        minimum: 1
        default: 500
        description: >
          Maximum iterations (early stop on fidelity; upstream 200k on a GPU); about 30 s on FAUST.
      batch:
        type: integer
        minimum: 1
        default: 1024
        description: Points per iteration (half by 3D area, half uniform in the square).
      lr:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-2
        description: Adam learning rate, cosine decay (upstream RMSprop 1e-4).
      normal_weight:
        type: number
        minimum: 0
        default: 1.0e-3
        description: Weight of the normal loss.
      seam_weight:
        type: number
        minimum: 0
        default: 0.1
        description: Weight of the seam-twin loss.
      fourier_octaves:
        type: integer
        minimum: 0
        default: 0
        description: >
          Fourier features sin/cos(2^k pi uv), k < this, fed to the MLP besides uv. Measured on FAUST
          tr_reg_001: 128 x 4 MLP with 8 octaves reaches 0.045 sqrt(area) after 1500 iterations (562 s),
          a 16..256 feature grid 0.0074 after 500 (94 s), both on a loaded machine.
      grid_levels:
        type: integer
        minimum: 0
        default: 3
        description: >
          Levels of the multi-resolution feature grid on the square fed to the MLP (0 = a plain MLP as
          upstream). Resolutions grid_base * 2^l, capped at grid_max. FAUST tr_reg_007 after 500 iterations:
          16..64 x 8 features: position 0.0058 sqrt(area), normal median 19 deg; 16..256 x 4: 0.0084 and
          64 deg (fine levels see too few samples per cell and turn noisy).
      grid_base:
        type: integer
        minimum: 2
        default: 16
        description: Resolution of the coarsest grid level.
      grid_max:
        type: integer
        minimum: 2
        default: 64
        description: Resolution cap of the finest grid levels.
      grid_features:
        type: integer
        minimum: 1
        default: 8
        description: Feature channels per grid level.
      early_stop_error:
        type: number
        minimum: 0
        default: 0.002
        description: Stop once the validation position error (mean, units of sqrt(area)) is at most this.
      check_every:
        type: integer
        minimum: 1
        default: 250
        description: Iterations between validation checks (early stop).
      checkpoint_every:
        type: integer
        minimum: 1
        default: 250
        description: Iterations between checkpoints (a killed run resumes from the last one).
      seed:
        type: integer
        default: 0
        description: Random seed.

  distill_map:
    type: object
    additionalProperties: false
    default: {}
    description: The seamless map h distilled from the fuzzy matches (per pair).
    properties:
      surface:
        type: string
        enum: [neural, pl]
        default: neural
        description: >
          neural maps against B's neural surface f_B (stage overfit-fB); pl against B's exact
          piecewise-linear parameterisation (no overfit stage). The final maps go through the exact
          layouts either way. Measured (bench/results/surface.md): Acc neural 0.0983 / 0.0184 / 0.0724
          against pl 0.1024 / 0.0208 / 0.0775 on three FAUST dev pairs, in about 10-20 % more time
          (overfit-fB ~25 s); toy pair 0.030 against 0.046.
      neural_smoothness:
        type: string
        enum: [surface_map, h]
        default: h
        description: >
          With surface: neural, where the smoothness term acts: h = the Jacobian of h (as surface: pl
          does; only f_B is needed), surface_map = the Jacobian of f_B o h o f_A^-1 (also runs
          overfit-fA). FAUST tr_reg_002 -> tr_reg_007: Acc 0.098 with h in 260 s, 0.109 with surface_map
          in 578 s (pl: 0.102 in 289 s; bench/results/surface.md).
      iterations:
        type: integer
        minimum: 1
        default: 2000
        description: >
          Optimisation iterations (upstream 50k on a GPU). Where refine-map passes its checks its map replaces this
          one, which then only guides ZoomOut: on FAUST's tune rows 0, 2, 4, 6 distill-map's own map goes 0.069
          (2000) -> 0.078 (1000) -> 0.083 (500) and the final map 0.0201 -> 0.0198 -> 0.0202, for 60 -> 32 -> 16 s
          (bench/results/distill_iterations_faust_r.md), so FAUST's override runs 500 (outlier_every 100). Where
          refine-map keeps this map (its checks fail more often on TOSCA and SHREC'07, and on one's own meshes
          nobody has looked), fewer iterations cost accuracy, and on SHREC'19 500 guided refine-map worse on its
          three newest rows (0.041 -> 0.042): the default stays 2000.
      lr:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-3
        description: Adam learning rate (cosine decay).
      warmup:
        type: integer
        minimum: 0
        default: 50
        description: Linear learning-rate warm-up iterations (h starts as the identity; a full first step jolts it).
      weight_matches:
        type: number
        minimum: 0
        default: 1.0e+4
        description: alpha_1, L1 match term.
      weight_fold:
        type: number
        minimum: 0
        default: 1.0e+6
        description: alpha_2, fold/injectivity term.
      weight_cones:
        type: number
        minimum: 0
        default: 1.0e+6
        description: alpha_3, cone term.
      weight_seamless:
        type: number
        minimum: 0
        default: 1.0e+6
        description: alpha_4, seamless boundary term.
      weight_smooth:
        type: number
        minimum: 0
        default: 0.1
        description: alpha_5, Jacobian smoothness term.
      n_domain:
        type: integer
        minimum: 1
        default: 256
        description: Domain samples per iteration (fold and smoothness); upstream 1024.
      n_neighbours:
        type: integer
        minimum: 1
        default: 1
        description: Smoothness neighbours per domain sample; upstream 3.
      neighbour_sigma:
        type: number
        exclusiveMinimum: 0
        default: 0.02
        description: Std-dev of the neighbours' offsets in the square (which is 2 wide).
      n_boundary:
        type: integer
        minimum: 1
        default: 128
        description: Boundary samples per iteration (seamlessness).
      n_matches:
        type: integer
        minimum: 1
        default: 128
        description: Matches per iteration.
      outlier_fraction:
        type: number
        minimum: 0
        maximum: 1
        default: 0.2
        description: Fraction of the remaining matches dropped at each outlier step.
      outlier_every:
        type: integer
        minimum: 1
        default: 400
        description: Iterations between outlier steps (upstream 10k of 50k; four steps in the default 2000 iterations, as 100 gives in FAUST's 500).
      match_weight_growth:
        type: number
        exclusiveMinimum: 0
        default: 1.0
        description: Factor on the match weight at each outlier step (upstream 1.42; 1 = off).
      checkpoint_every:
        type: integer
        minimum: 1
        default: 100
        description: Iterations between checkpoints (a killed run resumes from the last one).
      seed:
        type: integer
        default: 0
        description: Random seed.

  refine_map:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Spectral refinement of our map (per pair, after distill-map): ZoomOut (pyFM) guided by
      distill-map's dense maps, each direction checked without ground truth, then B laid out again with its
      cones at the refined images of A's and h distilled afresh with the refined vertex correspondences as
      matches (relayout_b; else warm-started from distill-map's weights) (nssm/maps/refine.py,
      nssm/stages/refine_map.py). The method nssm is this stage's map when enabled, nssm_distill the map
      before it, nssm_zoomout the guided ZoomOut vertex map the final map is distilled from (vertex to vertex:
      neither seamless nor bijective).
    properties:
      enabled:
        type: boolean
        default: true
        description: >
          Run refine-map and score its map as nssm (distill-map's as nssm_distill, its ZoomOut vertex map as
          nssm_zoomout). false: nssm is distill-map's map and the stage is not in the DAG; then give distill-map
          the 2000 iterations (outlier_every 400) its map was measured at on its own (the workflow warns).
      start:
        type: string
        enum: [guided, our_map]
        default: guided
        description: >
          ZoomOut's start. guided: the functional map the zoomout baseline fits (pyFM's README: WKS,
          30 x 30, orientation term) with B's coordinate functions and their pull-backs through our map as
          three more descriptors, so that our map decides left from right; then ZoomOut from 30 to k_final
          in the baseline's steps of 5 (k_init and step are not used). our_map: the functional map read off our
          dense map at k_init eigenfunctions, ZoomOut to k_final (bench/results/refine_start_faust_r.md).
      guide_weight:
        type: number
        minimum: 0
        default: 1.0
        description: >
          start guided: scale of the three guiding descriptors (each of unit L2 norm, as each of the 50 WKS
          ones); 0 is the zoomout baseline's fit.
      landmark_weight:
        type: number
        minimum: 0
        default: 0.0
        description: >
          start guided: scale of the body landmarks' proximity fields (vit-features' vertex_landmark, the landmarks
          usable on both shapes; each of unit L2 norm) added as descriptors; 0 (the default, or no shared landmark)
          leaves them out. At 1.0 the four TOSCA pairs of bench/results/landmarks_refine_tosca_noniso.md were all
          worse (0.121 -> 0.197 mean, one swapped): the landmarks already shaped the map ZoomOut starts from.
      k_init:
        type: integer
        minimum: 2
        default: 20
        description: start our_map - eigenfunctions of the functional map read off our dense map.
      k_final:
        type: integer
        minimum: 2
        default: 100
        description: >
          Eigenfunctions after ZoomOut (both starts; 100 is the zoomout baseline's own end).
      step:
        type: integer
        minimum: 1
        default: 4
        description: start our_map - eigenfunctions added per ZoomOut iteration.
      max_inv_increase:
        type: number
        minimum: 0
        default: 0.25
        description: >
          A direction is rejected when ZoomOut's vertex map has this much more of its triangles
          inverted (the 3D test of evaluate) than our map: an orientation-reversed map inverts about
          half, a vertex map of the right orientation 5-10 %.
      max_displacement:
        type: number
        minimum: 0
        default: 0.25
        description: >
          A direction is rejected when its images move this far from our map's on average (in units of
          sqrt(area) of the target): ZoomOut then found another map than ours, not a refinement of it. With
          start guided, the accepted refinements of 13 FAUST pairs moved 0.02-0.19, about our map's own
          error there, and each was more accurate than our map (bench/results/refine_start_faust_r.md).
      area_normalize:
        type: boolean
        default: true
        description: >
          Scale both shapes to unit area before ZoomOut (as pyFM's documentation loads meshes: TriMesh(...,
          area_normalize=True)). Each eigenfunction is normalised by its shape's mass matrix, so without it a
          source larger than its target has smaller spectral coordinates, and ZoomOut's nearest-neighbour map
          collapses onto a few hundred target vertices: TOSCA 8_gorilla_02 -> 8_man_06 (2.7 times the area)
          0.52 against 0.11 with it (bench/results/refine_area_tosca_noniso.md). Without it the check rejected
          ZoomOut's A -> B direction on 31 of 61 TOSCA dev rows, all with gorilla_02, 03 or 04 as the source
          (areas 1.6-2.7; most of the people 0.45-0.87), so they kept distill-map's maps (bench/results/quality_tosca_noniso_area_normalize.md). The checks are
          scale-free either way.
      require_both_directions:
        type: boolean
        default: true
        description: >
          Refine only where both directions pass the per-direction check; where one fails, keep distill-map's
          maps (false: distil from the direction that passed). Where one direction moved too far, the other
          was no refinement either: of the 11 pairs measured with one direction rejected (SHREC'07 241 -> 245,
          TOSCA 8_gorilla_03 -> 8_woman_02..05 before and after the landmark cones), distilling from the
          other direction made 8 worse (0.066 -> 0.143 on 241 -> 245, 0.084 -> 0.557 on 8_woman_02) and 3
          better (0.245 -> 0.171 the most), those 3 all with cones from the fuzzy matches (before the landmark
          cones), every one of the 6 with landmark cones worse.
      final_check:
        type: boolean
        default: true
        description: >
          After the second distillation, keep distill-map's maps instead where the refined ones lie much
          farther from the pair's fuzzy matches (median 3D distance of each match's source image from its
          target, both directions, / sqrt(area); nssm.maps.refine.match_disagreement): more than
          final_check_max_ratio times and final_check_max_increase farther, or where they do not follow
          their own refined correspondences (final_check_max_fit), or where they fold many more of A's
          triangles in the square (final_check_max_extra_flipped). The artifact records the numbers
          and the verdict (attr final_check). The per-direction checks (inversions, displacement) pass maps
          that went astray: TOSCA 8_gorilla_03 -> 8_woman_02 with landmark cones, Acc 0.084 -> 0.557 at 2.5
          times the disagreement; SHREC'07 62 -> 63 (0.069 -> 0.092) at 1.56.
      final_check_max_ratio:
        type: number
        minimum: 1
        default: 1.5
        description: >
          See final_check. distill-map was fitted to the matches, so a better refined map still lies a
          little farther from them: 0.82-1.07 times on 6 FAUST pairs, 1.13-1.39 on TOSCA's gorilla_01 pairs, 1.53
          on SHREC'07 242 -> 245 (Acc 0.028 -> 0.018, kept by final_check_max_increase);
          bench/results/checks_<dataset>.md.
      final_check_max_increase:
        type: number
        minimum: 0
        default: 0.02
        description: See final_check (in units of sqrt(area)).
      final_check_max_fit:
        type: number
        minimum: 0
        default: 0.19
        description: >
          The final check also keeps distill-map's maps where a refined map lies farther than this, on average,
          from the refined vertex map it was distilled from (3D, / sqrt(area) of its target;
          nssm.maps.refine.match_fit; attrs match_fit_ab / match_fit_ba): the second distillation then settled
          into another map, e.g. a gorilla's head laid onto a woman's arm beside it, close in 3D but not on the
          surface (TOSCA 8_gorilla_05 -> 8_woman_08, Acc 0.116 -> 0.216 at 0.224). Chosen on TOSCA's tuning
          half: between its largest fit of a refinement that helped (0.151) and that pair's 0.224; FAUST's
          refined maps lie 0.010-0.018 from their matches, SHREC'07's up to 0.118, SHREC'19's up to 0.054
          (bench/results/checks_<dataset>.md).
      final_check_max_extra_flipped:
        type: number
        minimum: 0
        maximum: 1
        default: 0.01
        description: >
          The final check also keeps distill-map's maps where the refined ones leave more flipped triangles
          in the square than distill-map's, both untangled the same way (attrs n_flipped, n_flipped_distill),
          by more than this fraction of A's triangles (nssm.maps.refine.flip_check). A fold untangling
          cannot repair covers part of B twice: SHREC'07 225 -> 224 (tuning half) folded 313 of A's 12148
          triangles in one patch, Bij 0.028 and Acc 0.091, where distill-map's maps fold none (Bij 0.001, Acc
          0.082). Chosen on SHREC'07's tuning half, the only rows with such folds: 45 -> 44 folds 120 of 10794
          where distill-map's fold 49 (0.7 % more) and keeps the refined maps, Acc 0.056 against 0.088; on
          TOSCA, FAUST and SHREC'19 (landmark_tau 0.3) no refined map folds more than one triangle
          (bench/results/checks_flips_<dataset>.md).
      iterations:
        type: integer
        minimum: 1
        default: 4000
        description: >
          Iterations of the second distillation of h. With relayout_b (a fresh h), on the six FAUST tuning
          pairs (even rows 0-10): Acc 0.026 after 2000, 0.023 after 4000, better or level on each pair (h is still
          converging at 2000; seeds 0 and 1 gave 0.030 and 0.048 on tr_reg_000 -> tr_reg_001). It doubles the
          second distillation's time (bench/results/pair_budget.md). config.yaml keeps 2000 for the toy pair (0.019 against 0.018, 100 s less for the demo) and for TOSCA (gorilla -> human: the
          longer fit follows ZoomOut's errors, 0.161 -> 0.212 on its tuning pair 8_gorilla_03 -> 8_woman_02).
          Warm-started (relayout_b false), same pair: 0.0296 after 1000
          (lr 1e-3, 1024 matches a batch), 0.0271 after 2000 (512).
      lr:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-3
        description: Its Adam learning rate (cosine decay, no warm-up); 3e-4 gave 0.0321 after 1000 iterations.
      n_matches:
        type: integer
        minimum: 1
        default: 512
        description: Refined matches per iteration.
      n_domain:
        type: integer
        minimum: 0
        default: 0
        description: >
          Domain samples per iteration of the second distillation (its fold and smoothness terms; 0 = distill-map's
          distill_map.n_domain, 256). It sets a quarter to a third of an iteration's cost: 128 ran refine-map 1.25x
          faster (FAUST row 0: 165 s against 209 s, bench/results/pair_budget_n_domain256.md) for the same maps on
          FAUST (tune rows 0, 2, 4, 6: 0.0202 -> 0.0203; held out 1, 3, 5, 7: 0.0195 -> 0.0194) and slightly better
          ones on TOSCA rows 2, 3, 5, 6 (0.0562 -> 0.0550), so those two datasets' overrides run 128. On SHREC'19's
          105k-triangle scan 32 -> 29 it folded h in 1411 triangles (116 at 256), the final check kept distill-map's
          map and the pair went 0.040 -> 0.059 (bench/results/refine_n_domain.md): the default stays 256.
      weight_matches:
        type: number
        exclusiveMinimum: 0
        default: 3.0e+5
        description: >
          Weight of the match term of the second distillation (distill_map's is 1e4): its matches are ZoomOut's
          refined vertex map, denser and more accurate than distill-map's. Its ratio to the cone and seam
          weights is what matters (Adam does not see the overall scale): with those at 1e6 throughout, on
          tr_reg_000 -> tr_reg_001 / tr_reg_000 -> tr_reg_006 (4000 iterations) 1e4 gave Acc 0.023 / 0.020,
          1e5 0.020 / 0.019, 3e5 0.018 / 0.018, 1e6 0.016 / 0.019 (263 flips), but the seams opened
          (seam term 9e-7 at 1e4, 9e-5 at 3e5); hence constraint_growth.
      weight_cones:
        type: number
        minimum: 0
        default: 3.0e+7
        description: Final weight of the cone term of the second distillation (it grows to it, see constraint_growth).
      weight_seamless:
        type: number
        minimum: 0
        default: 3.0e+7
        description: >
          Final weight of the seam term of the second distillation: 100 x weight_matches, the ratio of
          distill_map's 1e6 to 1e4.
      constraint_growth:
        type: number
        minimum: 1
        default: 30.0
        description: >
          The cone and seam weights grow geometrically from weight_cones / constraint_growth (and
          weight_seamless / constraint_growth) at the first iteration to their full values at the last; 1 keeps
          them constant. Loose seams early let h follow the matches much sooner; the full weights at the end
          close the seams. Same two pairs, weight_matches 3e5: 30 gave Acc 0.017 / 0.020 with the seam term
          back at 3e-6 / 2e-6 (constant 3e7 from the start: 0.022 / 0.020, as with 1e4 matches).
      weight_smooth:
        type: number
        minimum: 0
        default: 0.1
        description: Weight of the Jacobian smoothness term (as distill_map's; 0.01 gave 0.0285 against 0.0271).
      fourier_octaves:
        type: integer
        minimum: 0
        default: 0
        description: >
          Only where B is not laid out again (relayout_b false, or its cones coincide). 0: distil h again from distill-map's weights (same network). k > 0: a fresh h whose first layer sees
          [p, sin(2^i pi p), cos(2^i pi p)], i < k, trained from the identity (a plain MLP is biased to smooth
          maps). Measured on FAUST tuning pairs (bench/results/quality_faust_r.md, notes there): 4 octaves
          gave Acc 0.030 against 0.048 warm-started on tr_reg_001 -> tr_reg_004 but 0.050 against 0.027 on
          tr_reg_000 -> tr_reg_001, and 30-238 flipped triangles in the square against 1-22: the warm start
          stays the default.
      h_width:
        type: integer
        minimum: 8
        default: 128
        description: >
          Width of the fresh h distilled onto B's new layout (relayout_b, or fourier_octaves > 0; MapNet's
          hidden layers, distill-map's h has 128). Ignored where h is warm-started from distill-map's weights.
          64 was worse on all six FAUST tuning pairs (Acc 0.0239 against 0.0207) for about a third less
          time (bench/results/refine_h_width_faust_r.md).
      h_blocks:
        type: integer
        minimum: 1
        default: 4
        description: >
          Residual blocks (two width-wide linears each) of the fresh h distilled onto B's new layout (relayout_b,
          or fourier_octaves > 0; distill-map's h has 4). Ignored where h is warm-started from distill-map's weights.
          2 was worse on all four FAUST tuning pairs (Acc 0.0226 against 0.0203) for 1.7x less training time
          (bench/results/refine_h_blocks_faust_r.md).
      relayout_b:
        type: boolean
        default: true
        description: >
          Before the second distillation, move B's cones to the images of A's cones under the accepted refined
          map, cut and lay out B again (cut_slim's settings), and distil a fresh h (distill-map's network and
          warmup) onto that layout with B's piecewise-linear surface. The cone loss pins h(cone of A) to the
          cone of B, so cones picked from fuzzy matches (0.02-0.36 sqrt(area) off on FAUST) pull the whole map
          off. On FAUST rows 0-7: Acc 0.042 mean (tune half 0.028) against 0.066 (0.039) warm-started on the old
          layout, better on 6 pairs of 8, worse by 0.002 and 0.005 on 2 (bench/results/quality_faust_r.md and
          quality_faust_r_no_relayout.md). false: warm-start h on cut-slim's layout of B. Where the moved cones
          cannot be cut (two coincide), the warm start is used and the artifact says why.
      max_cone_move:
        type: number
        minimum: 0
        default: 0.25
        description: >
          relayout_b - a cone of B moves to the refined image of A's cone only where that lies within this
          distance (3D, in sqrt(area(B))) of B's current cone; farther, the cone stays (the artifact's
          relayout_reason says which). A refined map can be accurate on average and still send one cone to
          another limb: TOSCA 8_gorilla_02 -> 8_man_06 and -> 8_woman_01 moved the right elbow 0.63 and 0.67,
          every other cone of eight tune rows moved at most 0.19, and those two maps went from 0.131 to 0.216
          and 0.302 (bench/results/quality_tosca_noniso_area_normalize.md). 0.25 is max_displacement's value.
      untangle:
        type: boolean
        default: true
        description: >
          Repair the folds of the final h before its maps are stored (nssm/maps/untangle.py): the free vertices
          around each group of flipped triangles, grown a ring at a time, are moved to untangle them
          (Garanzha et al. 2021's foldover-free energy, A's layout as the reference shape) with the rest of
          the map and the whole cut boundary held, so seams stay as h made them. h itself is kept; the
          artifact records its own flips (untangle_flipped_before) beside what is left (n_flipped).
      outlier_every:
        type: integer
        minimum: 0
        default: 0
        description: Drop the worst outlier_fraction of the remaining matches every this many iterations (0 = never).
      outlier_fraction:
        type: number
        minimum: 0
        maximum: 1
        default: 0.0
        description: Fraction of the remaining matches dropped at each outlier step.
      max_round_trip:
        type: number
        minimum: 0
        default: 0.0
        description: >
          Distil only from the refined correspondences that come back within this distance (3D, sqrt(area)
          of their own shape) after the other direction's ZoomOut vertex map: where ZoomOut collapses a patch
          onto a few vertices, only one vertex of the patch returns to itself. 0 keeps them all.
      rounds:
        type: integer
        minimum: 1
        default: 1
        description: >
          Refinement rounds. Each round after the first runs ZoomOut again (its guide the last round's final
          maps instead of distill-map's), lays B out again and distils h afresh, and is checked by the final
          check against the round before; a round that fails it, or refines nothing, ends the rounds and
          leaves the last passed round's maps. Each round costs about as much as the first.
      fallback_guide_weight:
        type: number
        minimum: 0
        default: 0.0
        description: >
          > 0: a first round whose ZoomOut is rejected in a direction or whose maps fail the final check is run
          once more with guide_weight set to this (ZoomOut's fit held closer to distill-map's maps), checked
          the same way; later rounds keep it. 0: no second try. The second try costs about a round.
      seed:
        type: integer
        default: 0
        description: Random seed of the second distillation.

  evaluate:
    type: object
    additionalProperties: false
    default: {}
    description: Acc / Bij / Inv against the dataset's ground truth (per pair).
    properties:
      symmetric:
        type: boolean
        default: true
        description: Also report the symmetry-tolerant accuracy where the dataset has a symmetric ground truth.
      curve_max:
        type: number
        exclusiveMinimum: 0
        default: 0.5
        description: Largest error threshold of the cumulative curve.
      curve_steps:
        type: integer
        minimum: 2
        default: 101
        description: Thresholds of the cumulative curve.
      bij_max_vertices:
        type: integer
        minimum: 0
        default: 6000
        description: >
          Bij is evaluated on all vertices of A up to this many, else on a seeded uniform random subset of this
          many (recorded as bij_vertices): one geodesic solve per vertex made a 52k-vertex SHREC'19 scan take
          22 minutes per method. FAUST and TOSCA (at most 5004 vertices) are evaluated whole. 0 = always all.

  baseline_icp:
    type: object
    additionalProperties: false
    default: {}
    description: >
      The ICP baseline (per pair), "nearest neighbour after our alignment": A rotated by the align stage's
      yaw, rigid ICP onto B (trimesh.registration.icp), then closest points both ways.
    properties:
      use_alignment:
        type: boolean
        default: true
        description: Rotate A by the align artifact's yaw before ICP (its refined yaw where the surface method gave one; false starts from the intake poses).
      scale:
        type: boolean
        default: false
        description: Let ICP fit a uniform scale as well (intake already scales both to a unit bounding box).
      max_iterations:
        type: integer
        minimum: 1
        default: 50
        description: ICP iterations at most.
      threshold:
        type: number
        minimum: 0
        default: 1.0e-7
        description: Stop when ICP's mean squared matching distance improves by less than this.
