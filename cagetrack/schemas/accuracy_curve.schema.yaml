$schema: "https://json-schema.org/draft/2020-12/schema"
title: cagetrack accuracy curve (results/<capture>/fit/accuracy_curve.json)
description: >
  The paper's Fig. 5 for one fit-mode run (setting report.accuracy_curve): the fit's vertex
  error against the share of constrained vertices. At every share the constraints and the
  Laplacian weight are chosen as plan_fit chooses them with the run's fit settings
  (strategy, seed, weight, options, calibration frames; at least minimum_constraints),
  and the frames listed are fitted and measured against their meshes. Lengths are in the
  capture's units. Written and read by cagetrack.fit.curve.
type: object
required: [format, format_version, capture, units, frames, sequence_frames, calibration_frames,
           template_diagonal, strategy, seed, laplacian_weight, options, minimum_constraints,
           rows]
additionalProperties: false
properties:
  format: {const: accuracy_curve, description: The format's name.}
  format_version: {const: 1, description: Version of this format.}
  capture: {type: string, description: Capture name.}
  units: {type: string, description: Length unit of the capture.}
  frames:
    type: array
    items: {type: integer}
    minItems: 1
    description: "The frames fitted and measured, evenly spaced over the sequence (all of them when it has no more than report.accuracy_frames)."
  sequence_frames: {type: integer, minimum: 1, description: Frames of the capture.}
  calibration_frames:
    type: array
    items: {type: integer}
    description: "The frames the automatic Laplacian weight is chosen on and the adaptive constraints are placed on (fit.calibration_frames of them, evenly spaced); empty when neither needs them."
  template_diagonal: {type: number, exclusiveMinimum: 0, description: "The template's bounding-box diagonal, the length the _pct_diag errors are percentages of."}
  strategy: {enum: [random, even, adaptive], description: "How the constrained vertices are chosen at every share (fit.constraint_strategy; a run with fit.constraints_file uses it too)."}
  seed: {type: integer, description: Seed of the constraint choice (fit.seed).}
  laplacian_weight:
    oneOf: [{type: number, minimum: 0}, {const: auto}]
    description: "The setting fit.laplacian_weight: a scale-free weight used at every share, or auto (chosen at every share)."
  options: {type: object, description: "The fit's options: rotations, loss, huber_threshold, iterations, temporal_weight."}
  minimum_constraints: {type: integer, minimum: 1, description: "Least number of constraints at any share (3 per cage vertex, as plan_fit): the shares below it all get it."}
  rows:
    type: array
    minItems: 1
    description: One per share, in increasing order.
    items:
      type: object
      required: [fraction, constraints, constraint_fraction, laplacian_weight, weight_choice,
                 rms_error, max_error, rms_error_pct_diag, max_error_pct_diag]
      additionalProperties: false
      properties:
        fraction: {type: number, exclusiveMinimum: 0, maximum: 1, description: The share asked for.}
        constraints: {type: integer, minimum: 1, description: "Constrained vertices s."}
        constraint_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, description: "s / m, the share constrained."}
        laplacian_weight: {type: number, minimum: 0, description: The scale-free Laplacian weight used.}
        weight_choice: {enum: [fixed, heldout, loo], description: "How it was set: fixed by the setting, heldout (the least RMS error of the unconstrained vertices of the calibration frames) or loo (leave-one-out of the constraints, when every vertex is constrained)."}
        rms_error: {type: number, minimum: 0, description: "RMS vertex distance over every vertex of the frames, scene units."}
        max_error: {type: number, minimum: 0, description: "Largest vertex distance in any of the frames, scene units."}
        rms_error_pct_diag: {type: number, minimum: 0, description: rms_error as % of template_diagonal.}
        max_error_pct_diag: {type: number, minimum: 0, description: max_error as % of template_diagonal.}
