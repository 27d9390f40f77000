$schema: "https://json-schema.org/draft/2020-12/schema"
title: cagetrack workflow configuration (config/config.yaml)
type: object
additionalProperties: false
properties:
  capture:
    description: The capture folder to process, or "synthetic" for the embedded default capture.
    type: string
    default: synthetic
  cage_vertices:
    description: Target number of vertices of a generated cage.
    type: integer
    minimum: 8
    default: 141
  cage_clearance:
    description: Least distance between template and generated cage, as a fraction of the template's bounding-box diagonal.
    type: number
    exclusiveMinimum: 0
    default: 0.01
  tet_edge_length:
    description: Target tet edge length as a fraction of the cage's bounding-box diagonal (smaller is finer and slower).
    type: number
    exclusiveMinimum: 0
    maximum: 0.5
    default: 0.02
  coordinates:
    description: "Generalized barycentric coordinates of the rig: harmonic (Joshi et al. 2007, the paper's choice; Laplace's equation on a tet mesh) or mean_value (Ju et al. 2005; closed form, may be negative)."
    enum: [harmonic, mean_value]
    default: harmonic
  solver:
    description: Sparse factorization used for the harmonic coordinates.
    enum: [superlu, cholespy]
    default: cholespy
  constraint_fraction:
    description: Share of template vertices used as positional constraints in every frame (1 = all).
    type: number
    exclusiveMinimum: 0
    maximum: 1
    default: 0.05
  constraint_strategy:
    description: "How the constrained vertices are chosen: random (uniformly, the paper's choice) or even (spread evenly over the template's surface)."
    enum: [random, even]
    default: even
  fit_rotations:
    description: Rotate each cage vertex's rest differential coordinate by its one-ring's rotation in the current fit (one refinement pass per frame).
    type: boolean
    default: true
  fit_loss:
    description: "Loss on the positional constraints: l2 (least squares, the paper) or huber (iteratively reweighted, bounded pull of outlier vertices)."
    enum: [l2, huber]
    default: l2
  laplacian_weight:
    description: Scale-free weight of the cage Laplacian smoothness term (0 = none).
    type: number
    minimum: 0
    default: 0.1
  seed:
    description: Seed of the random constraint choice.
    type: integer
    default: 0
  frames_per_job:
    description: Frames per fit, regenerate and score job.
    type: integer
    minimum: 1
    default: 25
  overlay_frames:
    description: Number of frames, evenly spaced, for which overlay pictures are drawn in the overlay cameras.
    type: integer
    minimum: 0
    default: 3
  overlay_cameras:
    description: 'Cameras in which the overlay frames are drawn: "all", or a list of camera names (e.g. ["1", "5"]).'
    oneOf:
      - const: all
      - type: array
        items: {type: [string, integer]}
        minItems: 1
    default: all
  report_worst_views:
    description: Number of views (frame, camera) with the largest silhouette overlap error, at most one per frame, whose pictures (cage, wireframe, overlap) the report draws.
    type: integer
    minimum: 0
    default: 4
  sequence_format:
    description: "File format of the exported per-frame mesh and cage sequence (export/sequence/mesh_NNNN, cage_NNNN): ply (binary, float32; ~1 ms a 10k-vertex frame) or obj (text, every float64 digit; ~0.25 s a frame)."
    enum: [ply, obj]
    default: ply
