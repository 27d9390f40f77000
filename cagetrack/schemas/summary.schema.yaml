$schema: "https://json-schema.org/draft/2020-12/schema"
title: cagetrack run summary (results/<capture>/summary.json)
description: >
  One run of the workflow on one capture. Vertex errors are against the capture's input
  frames (fit mode) or its ground truth (track mode; null without one); lengths are in the
  capture's units. Version 2 added mode, track_options and drift_pct_diag, and made the
  fit's parameters and the vertex errors optional. Version 3 replaced drift_pct_diag with
  error_by_tenth_pct_diag (a hard late pose is not drift) and added tracking. Per-frame and per-view values are in metrics.csv
  and camera_metrics.csv (schemas/metrics.schema.yaml).
type: object
required: [format_version, capture, mode, frames, model_vertices, cage_vertices,
           rms_error, max_error, rms_error_pct_diag, edge_length_variation, volume_variation,
           silhouette_overlap_error, bytes_mesh_sequence, bytes_cage_sequence, seconds]
additionalProperties: false
$defs:
  view:
    type: object
    required: [frame, camera, silhouette_overlap_error]
    additionalProperties: false
    properties:
      frame: {type: integer}
      camera: {type: string}
      silhouette_overlap_error: {type: number, minimum: 0}
properties:
  format_version: {const: 3, description: Version of this format.}
  capture: {type: string, description: Capture name.}
  mode: {enum: [fit, track], description: "fit: cages fitted to meshes in correspondence; track: cages tracked from the observations."}
  track_options: {type: object, description: "Track mode: the tracker's parameters."}
  tracking:
    type: object
    description: "Track mode: what the tracker decided and how well it says it fit, without ground truth."
    required: [reconstruction, lost_frames, recovered_frames, unrecovered_frames, misfit_mean, misfit_max]
    additionalProperties: false
    properties:
      reconstruction:
        type: [object, "null"]
        description: "What the reconstructions were taken for: kind (surface or visual_hull), source (setting or auto), share_off_cones (auto: the share of their points further than 1% of the diagonal from every silhouette cone), points (examined); null without reconstructions."
      lost_frames: {type: array, items: {type: integer}, description: "Frames whose first attempt was out of line with the recent frames (residual or silhouette misfit): searched for again more widely."}
      recovered_frames: {type: array, items: {type: integer}, description: "Those whose best attempt was back in line."}
      unrecovered_frames: {type: array, items: {type: integer}, description: "Those whose best attempt was still out of line (kept out of the next frames' prediction)."}
      misfit_mean: {type: [number, "null"], minimum: 0, description: "Mean over frames of the tracker's own silhouette misfit (metrics.csv tracking_misfit); null without silhouettes."}
      misfit_max: {type: [number, "null"], minimum: 0, description: "Its largest frame."}
  error_by_tenth_pct_diag:
    type: [object, "null"]
    description: "RMS vertex error (% of the diagonal) of the first and of the last tenth of the frames (first_tenth, last_tenth): how the error changed over the sequence, which follows its poses; null without vertex errors."
  units: {type: string, description: Length unit of the capture.}
  fps: {type: number, exclusiveMinimum: 0, description: Frame rate of the capture.}
  frames: {type: integer, minimum: 1, description: Frames fitted and scored.}
  first_frame: {type: integer, description: First frame number.}
  last_frame: {type: integer, description: Last frame number.}
  cameras: {type: integer, minimum: 0, description: Cameras scored.}
  camera_names: {type: array, items: {type: string}, description: Their names, in capture order.}
  model_vertices: {type: integer, minimum: 1, description: Template vertices m.}
  model_faces: {type: integer, minimum: 1, description: Template triangles.}
  cage_vertices: {type: integer, minimum: 4, description: Cage vertices n.}
  cage: {type: object, description: "How the cage was obtained: source, genus, reference_frame (the frame it was built and rigged around; null: the template)."}
  coordinates: {type: string, description: "Generalized barycentric coordinates of the rig (harmonic, mean_value)."}
  constraint_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, description: Share of template vertices constrained.}
  laplacian_weight: {type: number, minimum: 0, description: Scale-free weight of the cage Laplacian term.}
  laplacian_weight_effective: {type: [number, "null"], minimum: 0, description: "The weight actually used, laplacian_weight times ||H_S||^2 / ||L||^2."}
  weight_choice: {enum: [fixed, heldout, loo], description: "How laplacian_weight was set: fixed by the configuration, heldout (the least RMS error of the unconstrained vertices of calibration frames) or loo (leave-one-out of the constraints on calibration frames, when every vertex is constrained)."}
  constraint_strategy: {enum: [random, even, adaptive, explicit], description: How the constrained vertices were chosen.}
  fit_options: {type: object, description: "The fit's options: rotations, loss, huber_threshold, iterations, temporal_weight."}
  seed: {type: integer, description: Seed of the constraint choice.}
  rms_error: {type: [number, "null"], minimum: 0, description: "RMS vertex error over all vertices and frames, scene units."}
  max_error: {type: [number, "null"], minimum: 0, description: "Largest vertex error over all frames, scene units."}
  rms_error_pct_diag: {type: [number, "null"], minimum: 0, description: "rms_error as % of the template's bounding-box diagonal."}
  edge_length_variation: {type: number, minimum: 0, description: "Mean over frames of the mean relative edge-length difference |l - l*| / l*."}
  edge_length_variation_max: {type: number, minimum: 0, description: The same in the worst frame.}
  volume_variation: {type: number, minimum: 0, description: "RMS over frames of the relative volume difference (V - V*) / V*."}
  volume_variation_max: {type: number, minimum: 0, description: "Largest |V - V*| / V* of any frame."}
  silhouette_overlap_error: {type: number, minimum: 0, description: "Mean over cameras and frames of |observed XOR rendered| / |observed|."}
  silhouette_overlap_error_max: {type: number, minimum: 0, description: The same in the worst view (frame and camera).}
  silhouette_overlap_error_per_camera:
    type: object
    additionalProperties: {type: number, minimum: 0}
    description: Mean over frames, per camera name.
  worst_views:
    type: array
    items: {$ref: "#/$defs/view"}
    description: "The views with the largest silhouette overlap error, at most one per frame, worst first; the report shows their overlays."
  bytes_mesh_sequence: {type: integer, minimum: 0, description: Bytes of the input mesh files.}
  bytes_cage_sequence: {type: integer, minimum: 0, description: "Bytes of the exported cage animation (rig + cages), export/cage_animation.h5."}
  bytes_cages: {type: integer, minimum: 0, description: "Of which the per-frame cage positions."}
  bytes_rig: {type: integer, minimum: 0, description: "Of which the rest: H, rest cage, connectivities, HDF5 overhead."}
  bytes_mesh_positions_float32: {type: integer, minimum: 0, description: "Bytes of the input frames' vertex positions as raw float32 (frames x m x 12), the size of a binary mesh cache."}
  bytes_usd: {type: integer, minimum: 0, description: "Bytes of export/cage_animation.usd (regenerated mesh and cage, time-sampled)."}
  rig_files:
    type: object
    description: "The rig exports (export/cage_rig.usda, export/cage_rig.glb) read back as a client skins them, against H @ cages of every frame of export/cage_animation.h5."
    additionalProperties:
      type: object
      required: [bytes, weights, rms_error, max_error, rms_error_pct_diag, max_error_pct_diag]
      additionalProperties: false
      properties:
        bytes: {type: integer, minimum: 0, description: Bytes of the file.}
        weights: {type: integer, minimum: 1, description: Skin weights per template vertex.}
        rms_error: {type: number, minimum: 0, description: "RMS vertex distance over all frames, scene units."}
        max_error: {type: number, minimum: 0, description: "Largest vertex distance in any frame, scene units."}
        rms_error_pct_diag: {type: number, minimum: 0, description: "rms_error as % of the template's bounding-box diagonal."}
        max_error_pct_diag: {type: number, minimum: 0, description: "max_error as % of the template's bounding-box diagonal."}
  rig_checks: {type: object, description: Measured properties of H (see schemas/rig.yaml).}
  seconds:
    type: object
    description: Wall-clock seconds per stage (sum over the stage's jobs).
    required: [prepare_cage, rig, regenerate, score, report]
    additionalProperties: {type: number, minimum: 0}
  jobs:
    type: object
    description: Per stage, its number of jobs, the slowest job's seconds and the largest resident memory (MB; null when not measured).
    additionalProperties:
      type: object
      required: [jobs, longest_seconds, max_rss_mb]
      additionalProperties: false
      properties:
        jobs: {type: integer, minimum: 1}
        longest_seconds: {type: number, minimum: 0}
        max_rss_mb: {type: [number, "null"], minimum: 0}
