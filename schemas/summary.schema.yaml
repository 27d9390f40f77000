$schema: "https://json-schema.org/draft/2020-12/schema"
title: cagetrack run summary (results/<capture>/summary.json)
description: >
  One run of the workflow on one capture. Errors are against the capture's input frames;
  lengths are in the capture's units.
type: object
required: [format_version, capture, frames, model_vertices, cage_vertices, constraint_fraction,
           rms_error, max_error, rms_error_pct_diag, edge_length_variation, volume_variation,
           silhouette_overlap_error, bytes_mesh_sequence, bytes_cage_sequence, seconds]
properties:
  format_version: {const: 1, description: Version of this format.}
  capture: {type: string, description: Capture name.}
  units: {type: string, description: Length unit of the capture.}
  frames: {type: integer, minimum: 1, description: Frames fitted and scored.}
  cameras: {type: integer, minimum: 0, description: Cameras scored.}
  model_vertices: {type: integer, minimum: 1, description: Template vertices m.}
  cage_vertices: {type: integer, minimum: 4, description: Cage vertices n.}
  constraint_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, description: Share of template vertices constrained.}
  laplacian_weight: {type: number, minimum: 0, description: Scale-free weight of the cage Laplacian term.}
  seed: {type: integer, description: Seed of the constraint choice.}
  rms_error: {type: number, minimum: 0, description: "RMS vertex error over all vertices and frames, scene units."}
  max_error: {type: number, minimum: 0, description: "Largest vertex error over all frames, scene units."}
  rms_error_pct_diag: {type: number, minimum: 0, description: "rms_error as % of the template's bounding-box diagonal."}
  edge_length_variation: {type: number, minimum: 0, description: "Mean over frames of the mean relative edge-length difference |l - l*| / l*."}
  volume_variation: {type: number, minimum: 0, description: "RMS over frames of the relative volume difference (V - V*) / V*."}
  silhouette_overlap_error: {type: number, minimum: 0, description: "Mean over cameras and frames of |observed XOR rendered| / |observed|."}
  bytes_mesh_sequence: {type: integer, minimum: 0, description: Bytes of the input mesh files.}
  bytes_cage_sequence: {type: integer, minimum: 0, description: "Bytes of the exported cage animation (rig + cages), export/cage_animation.h5."}
  cage: {type: object, description: "How the cage was obtained (source, genus)."}
  rig_checks: {type: object, description: Measured properties of H (see schemas/rig.yaml).}
  seconds:
    type: object
    description: Wall-clock seconds per stage (sum over the stage's jobs).
    required: [prepare_cage, rig, fit, regenerate, score, report]
    additionalProperties: {type: number, minimum: 0}
