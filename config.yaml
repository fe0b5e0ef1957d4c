# nssm workflow configuration. Every key is documented (type, default, meaning) in
# workflow/schemas/config.schema.yaml; unknown keys and wrong types are errors.
# Switch from the toy pair to the FAUST dev pairs with:  snakemake --config run=faust_r

run: toy
results: results
device: auto   # where the training loops and the dinov2 backend run: auto (a CUDA GPU where one is seen, else the CPU), cpu, cuda[:N]
baselines: [zoomout, zoomout_unit, zoomout_paper, icp, bim]   # zoomout: pyFM's README setting (zoomout_unit: at unit areas); zoomout_paper: the paper's; bim only where the dataset ships its results (tosca_noniso, shrec07)

datasets:
  toy:
    adapter: toy
    root: data/toy
    pairs: data/toy/pairs.txt
    overrides:
      # the demo: 2000 iterations give 0.019 against 4000's 0.018 on the toy pair, in 100 s less
      refine_map: {iterations: 2000}
  mine:
    # One's own meshes, no ground truth: `snakemake --cores 2 maps --config run=mine` exports the map of
    # every pair of mesh files the list names (relative to root; .off/.obj/.ply/.stl).
    adapter: files
    root: data/toy
    pairs: data/toy/files_pairs.txt
  faust_r:
    adapter: faust_r
    root: ../shared/data/faust_r
    pairs: ../shared/data/faust_r/pairs.txt
    overrides:
      # refine-map passes on these pairs and distils afresh, so distill-map's map only guides its ZoomOut: 500
      # iterations give the same final map as 2000 (tune rows 0, 2, 4, 6: 0.0201 -> 0.0202; held out 1, 3, 5, 7:
      # 0.0196 -> 0.0195) for 17 s instead of 65-77 s (bench/results/distill_iterations_faust_r.md)
      distill_map: {iterations: 500, outlier_every: 100}
      # half the second distillation's domain samples: 1.25x faster, the same maps (bench/results/refine_n_domain.md)
      refine_map: {n_domain: 128}
  shrec07:
    adapter: shrec07
    root: ../shared/data/shrec07
    pairs: ../shared/data/shrec07/pairs.txt
    overrides:
      # orientations vary within classes (../shared/data/README.md, "Orientation"): each shape is turned to
      # stand like the shape it is first paired with (bench/results/up_match_shrec07.md)
      intake: {up_axis: match}
  shrec07_extra:
    # within-class pairs of the same 114 meshes beyond BIM's 17 (none of them, no genus > 0 mesh): each class's
    # meshes 1-2, 3-4 and 5-6 of the six shipped; never used to choose a setting (data/shrec07_extra/README.md)
    adapter: shrec07
    root: ../shared/data/shrec07
    pairs: data/shrec07_extra/pairs.txt
    overrides:
      intake: {up_axis: match}
  shrec19:
    adapter: shrec19
    root: ../shared/data/shrec19
    pairs: ../shared/data/shrec19/pairs.txt
    overrides:
      # SHREC'19 holds open scans (holes of 32-40 edges) and one shape with a stray component.
      # Up axes are mixed (+Z for 9 of the 12 dev scans, +Y for 3), head up along the longest side.
      intake: {close_holes_max_edges: 64, keep_largest_component: true, up_axis: auto}
      # landmark cones at the separation the matches' cones use: on the tuning rows 8 and 10 (16 -> 25, 17 -> 25)
      # landmark_tau 0.5 swaps a heel or a foot for an elbow or the nose and gave 0.101 (165 flipped triangles) and
      # 0.066 against 0.056 and 0.063 (bench/results/quality_shrec19_rows8-14_landmark_tau.md, _rows8_10_tau03.md)
      cone_selection: {landmark_tau: 0.3}
  tosca_noniso:
    adapter: tosca_noniso
    root: ../shared/data/tosca_noniso
    pairs: ../shared/data/tosca_noniso/test_pairs.txt
    overrides:
      # TOSCA stands along +Z (a standing woman spans 0.25 x 0.26 x 1.0 in x, y, z)
      intake: {up_axis: "+Z"}
      # gorilla -> human: ZoomOut's vertex map is far less exact than on FAUST, and fitting it longer fits its
      # errors (tuning pair 8_gorilla_03 -> 8_woman_02: 0.161 after 2000 iterations, 0.212 after 4000), and
      # so does fitting it harder: the default weights gave 0.205 there and 971 flips on row 1
      # (bench/results/quality_tosca_noniso_refine_weights.md), so TOSCA keeps distill-map's constant weights
      # ... and ZoomOut's vertex maps collapse patches there: distilling only from the correspondences whose round
      # trip comes back within 0.1 sqrt(area) took 24 rows from 0.085 to 0.081 (16 tune rows 0.082 -> 0.080, 8 held
      # out 0.090 -> 0.082; 12 better, 5 worse), Bij 0.0075 -> 0.0069 (bench/results/quality_tosca_noniso_round_trip01.md,
      # _round_trip01_more.md, _round_trip01_6more.md; 0.05 gave the same on the first 8 rows, _round_trip005.md)
      # ... and a second round from the first round's maps took the five refined tune rows of 0, 24, 30, 46, 52, 64,
      # 66, 90 from 0.044 / 0.085 / 0.088 / 0.069 / 0.091 to 0.044 / 0.079 / 0.075 / 0.056 / 0.079 (the other three
      # keep distill-map's maps; bench/results/quality_tosca_noniso_rounds2.md); 24 rows 0.081 -> 0.079 (16 tune
      # 0.080 -> 0.077, 8 held out 0.082 -> 0.081; 11 better, 4 worse), for a second refine-map round's time
      # (quality_tosca_noniso_rounds2_24rows.md)
      # ... and a first round that fails runs again with the guide at 30: the tune rows 52, 64, 90 whose first round
      # fails the final check 0.154 / 0.137 / 0.116 -> 0.068 / 0.076 / 0.061 (3: 0.103 mean, 10: 0.083, 30: 0.068,
      # 100: 0.073; bench/results/refine_fallback_guide_tosca_noniso.md); a guide of 3 everywhere lost on rows that
      # pass (0.063 -> 0.070 on rows 0, 30, 46, 66, refine_guide_weight_tosca_noniso.md)
      # ... and 128 domain samples a distillation iteration: rows 2, 3, 5, 6 0.0562 -> 0.0550 (refine_n_domain.md)
      refine_map: {iterations: 2000, weight_matches: 1.0e+4, weight_cones: 1.0e+6, weight_seamless: 1.0e+6,
                   constraint_growth: 1.0, max_round_trip: 0.1, rounds: 2, fallback_guide_weight: 30.0, n_domain: 128}

intake:
  merge_tolerance: 1.0e-10
  degenerate_area_tolerance: 1.0e-14
  close_holes_max_edges: 0
  keep_largest_component: false
  split_non_manifold_vertices: true
  fix_orientation: true
  up_axis: "+Y"
  up_match_samples: 1500
  upright: auto            # stand up a person lying down (the pose model's body axis > upright_min_tilt_deg from up)
  upright_min_tilt_deg: 45
  upright_min_landmarks: 10
  upright_n_yaw: 8
  upright_model_path: models/pose_landmark_full.tflite
  decimate_to: 0           # N > 0: a mesh with more faces is decimated to N (pymeshlab quadric edge collapse; numbering kept)

render_views:
  n_yaw: 20
  n_roll: 10
  elevations_deg: []
  resolution: 448
  lights: coloured
  camera_distance: 15.0
  yfov_deg: 7.0
  shadows: true

vit_features:
  backend: auto
  onnx_path: models/dinov2_vits14.onnx
  patch_size: 14
  match_block: 9
  align_block: 11
  saliency_threshold: 0.05
  embedded_n_eigenpairs: 100
  embedded_n_descriptors: 64
  embedded_normal_weight: 0.5
  embedded_position_weight: 1.0
  landmarks: auto         # body landmarks by MediaPipe's pose model where it is installed (make setup), else off
  landmark_model_path: models/pose_landmark_full.tflite
  landmark_max_roll_deg: 18
  landmark_min_score: 0.5
  landmark_min_median_score: 0.9
  landmark_min_visibility: 0.5
  landmark_agree_radius: 0.1
  landmark_min_confidence: 0.5
  landmark_turns: true     # also read the crops turned by 90/180/270 degrees; kept where more landmarks are usable (a person lying down)
  landmark_wide_margin: 2.0  # fewer than 3 usable landmarks: read again with crops twice the silhouette's square
  landmark_wide_min_usable: 6  # ... kept only with this many usable (a SHREC'07 hand gets 5)
  landmark_side_check: true  # a foot/hand landmark that lies on the other side's limb is not used
  landmark_sigma: 0.15

align:
  enabled: true
  method: auto            # surface for the embedded backend, views (the paper's) for dinov2
  surface_position_weight: 0.5
  surface_normal_weight: 1.0
  surface_samples: 1500
  surface_refine_candidates: 3
  surface_landmark_weight: 1.0

lift_matches:
  foreground_only: true
  landmark_weight: 1.0

cone_selection:
  n_cones: 3
  tau: 0.3
  tau_step: 0.05
  tau_min: 0.05
  layout_check: true
  landmark_cones: true      # three body landmarks found on both shapes are the cones; else from the fuzzy matches
  landmark_tau: 0.5         # landmark cones are first tried this far apart (tau is the matches' cones'): not all on the legs
  landmark_tau_min: 0.2     # landmark cones may be this close (tau lowered by tau_step) before the matches' are taken
  landmark_fill: true       # only one or two landmark cones: the matches fill the rest (else all three from the matches)

cut_slim:
  tutte_reweight_iterations: 10
  slim_max_iterations: 150
  slim_rel_tol: 3.0e-3
  slim_soft_p: 1.0e+8
  guide_b: matches        # B's cut follows the matched images of A's cut paths; none: its own shortest paths (the paper's)
  guide_select_radius: 0.02
  guide_tube_radius: 0.05
  guide_floor: 0.05
  guide_neighbours: 5

overfit:
  hidden: 64
  blocks: 2
  fourier_octaves: 0
  grid_levels: 3
  grid_base: 16
  grid_max: 64
  grid_features: 8
  iterations: 500
  batch: 1024
  lr: 1.0e-2
  normal_weight: 1.0e-3
  seam_weight: 0.1
  early_stop_error: 0.002
  check_every: 250
  checkpoint_every: 250
  seed: 0

distill_map:
  surface: neural
  neural_smoothness: h
  iterations: 2000         # FAUST's override: 500 (only a guide where refine-map passes; bench/results/distill_iterations_faust_r.md)
  lr: 1.0e-3
  warmup: 50
  weight_matches: 1.0e+4
  weight_fold: 1.0e+6
  weight_cones: 1.0e+6
  weight_seamless: 1.0e+6
  weight_smooth: 0.1
  n_domain: 256
  n_neighbours: 1
  neighbour_sigma: 0.02
  n_boundary: 128
  n_matches: 128
  outlier_fraction: 0.2
  outlier_every: 400
  match_weight_growth: 1.0
  checkpoint_every: 100
  seed: 0

refine_map:
  enabled: true
  start: guided
  guide_weight: 1.0
  landmark_weight: 0.0    # the landmarks as ZoomOut descriptors too: worse on TOSCA (bench/results/landmarks_refine_tosca_noniso.md)
  k_init: 20
  k_final: 100
  step: 4
  max_inv_increase: 0.25
  max_displacement: 0.25
  area_normalize: true         # unit area before ZoomOut: a larger source collapsed its map (bench/results/refine_area_tosca_noniso.md)
  require_both_directions: true  # one direction rejected: ZoomOut went elsewhere, keep distill-map's maps
  final_check: true           # keep distill-map's maps where the refined ones lie far from the fuzzy matches
  final_check_max_ratio: 1.5
  final_check_max_increase: 0.02
  final_check_max_fit: 0.19   # ... or where h does not follow its own refined correspondences (TOSCA's tuning half)
  final_check_max_extra_flipped: 0.01  # ... or where the refined maps fold this fraction of A's triangles more
  iterations: 4000
  lr: 1.0e-3
  n_matches: 512
  n_domain: 0                 # 0 = distill-map's 256; FAUST and TOSCA: 128 (bench/results/refine_n_domain.md)
  weight_matches: 3.0e+5
  weight_cones: 3.0e+7
  weight_seamless: 3.0e+7
  constraint_growth: 30.0
  weight_smooth: 0.1
  fourier_octaves: 0
  h_width: 128
  h_blocks: 4
  relayout_b: true
  max_cone_move: 0.25         # a cone farther than this from B's stays put (a refined map sent an elbow to another limb)
  untangle: true
  outlier_every: 0
  outlier_fraction: 0.0
  max_round_trip: 0.0         # > 0: refined correspondences whose round trip misses by more are not distilled from
  rounds: 1                   # > 1: refine again from the last round's maps while each round passes the final check
  fallback_guide_weight: 0.0  # > 0: a first round that fails runs once more with guide_weight this
  seed: 0

evaluate:
  symmetric: true
  curve_max: 0.5
  curve_steps: 101
  bij_max_vertices: 6000   # Bij on a seeded random subset of this many vertices of A where A has more (0 = all)

baseline_icp:
  use_alignment: true
  scale: false
  max_iterations: 50
  threshold: 1.0e-7
