$schema: "https://json-schema.org/draft/2020-12/schema"
title: cagetrack workflow configuration (config/config.yaml)
description: Top-level keys shared by the whole run, and one block of settings per stage; a rule hands its stage its block.
type: object
additionalProperties: false
properties:
  capture:
    description: The capture folder to process, or "synthetic" for the embedded default capture.
    type: string
    default: synthetic
  frames_per_job:
    description: Frames per fit, track, regenerate and score job.
    type: integer
    minimum: 1
    default: 25
  cage:
    description: The cage generated when the capture has none (prepare_cage).
    type: object
    additionalProperties: false
    default: {}
    properties:
      vertices:
        description: Target number of vertices of a generated cage.
        type: integer
        minimum: 8
        default: 141
      clearance:
        description: Least distance between template and generated cage, as a fraction of the template's bounding-box diagonal.
        type: number
        exclusiveMinimum: 0
        default: 0.005
      from_motion:
        description: "Build the cage knowing the capture's motion: up to 35 evenly spaced frames are read, and the simplification keeps more cage vertices where the motion is least rigid (joints, limbs passing close by). false: from the template alone."
        type: boolean
        default: true
      reference:
        description: "The pose a generated cage is built and rigged around: template, or auto: the template or the frame (of up to 35 evenly spaced ones) with the fewest limb contacts (places closer than 2% of the diagonal that are 8% apart in another frame), since a cage around touching limbs must join them. A capture's own cage is always rigged around the template."
        enum: [auto, template]
        default: auto
  tets:
    description: The cage's interior as tets (tetrahedralize), for harmonic coordinates only.
    type: object
    additionalProperties: false
    default: {}
    properties:
      edge_length:
        description: Target tet edge length as a fraction of the cage's bounding-box diagonal (smaller is finer and slower).
        type: number
        exclusiveMinimum: 0
        maximum: 0.5
        default: 0.02
      refinements:
        description: "fTetWild meshes at edge_length x 2^refinements, then every tet is split in eight at its edge midpoints that many times (red refinement): several times faster than fTetWild at the final edge length, with the same accuracy, since most of fTetWild's time goes into optimizing tets over the cage's whole bounding box; the weights may dip slightly below 0 (docs/benchmarks.md)."
        type: integer
        minimum: 0
        maximum: 3
        default: 1
      stop_energy:
        description: "fTetWild optimizes the tets until their AMIPS energy is below this (at most 10 passes). Larger is faster with worse tets, whose harmonic weights go further below 0 (docs/benchmarks.md)."
        type: number
        exclusiveMinimum: 3
        default: 10.0
  rig:
    description: The coordinates H of the template in the cage (rig).
    type: object
    additionalProperties: false
    default: {}
    properties:
      coordinates:
        description: "Generalized barycentric coordinates of the rig: harmonic (Joshi et al. 2007, the paper's choice; Laplace's equation on a tet mesh) or mean_value (Ju et al. 2005; closed form, may be negative)."
        enum: [harmonic, mean_value]
        default: harmonic
      solver:
        description: Sparse factorization used for the harmonic coordinates.
        enum: [superlu, cholespy]
        default: cholespy
  fit:
    description: "Fit mode (a capture with meshes in correspondence): the constrained vertices and the fit of eq. 3 (plan_fit)."
    type: object
    additionalProperties: false
    default: {}
    properties:
      constraint_fraction:
        description: "Share of template vertices used as positional constraints in every frame (1 = all); at least 3 per cage vertex, so a larger cage keeps being determined by the data."
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.05
      constraint_strategy:
        description: "How the constrained vertices are chosen: random (uniformly, the paper's choice), even (spread evenly over the template's surface), or adaptive (nine tenths even, the rest where the fit of the calibration frames is worst)."
        enum: [random, even, adaptive]
        default: adaptive
      constraints_file:
        description: "A text file of zero-based template vertex indices to constrain (whitespace or comma separated); overrides constraint_fraction and constraint_strategy. null: chosen by the strategy."
        type: [string, "null"]
        default: null
      seed:
        description: Seed of the random constraint choice.
        type: integer
        default: 0
      laplacian_weight:
        description: "Scale-free weight of the cage Laplacian smoothness term (0 = none), or auto: the candidate (quarter decades from 0.001 to 10) with the smallest RMS error of the unconstrained vertices on calibration_frames frames (leave-one-out of the constraints when every vertex is constrained)."
        oneOf:
          - type: number
            minimum: 0
          - const: auto
        default: auto
      calibration_frames:
        description: Number of frames, evenly spaced over the sequence, on which laplacian_weight auto is chosen and the adaptive constraints are placed.
        type: integer
        minimum: 1
        default: 8
      rotations:
        description: Rotate each cage vertex's rest differential coordinate by its one-ring's rotation in the current fit (one refinement pass per frame).
        type: boolean
        default: true
      loss:
        description: "Loss on the positional constraints: l2 (least squares, the paper) or huber (iteratively reweighted, bounded pull of outlier vertices)."
        enum: [l2, huber]
        default: l2
      huber_threshold:
        description: "With loss huber: constraint residuals longer than this many robust standard deviations (the frame's median residual length / 1.538, a Gaussian's sigma) get a bounded pull."
        type: number
        exclusiveMinimum: 0
        default: 4.0
      iterations:
        description: Refinement passes per frame of the rotation-aware coordinates and the huber reweighting (each pass is one more solve with the same factorization).
        type: integer
        minimum: 1
        default: 1
      temporal_weight:
        description: "Weight of the smoothing of every cage vertex's trajectory over time, (I + w T)^-1 on the per-frame fits with T the path Laplacian (a penalty on frame-to-frame velocity) (0 = off; frame jobs read enough neighbouring frames that chunked results match the whole sequence)."
        type: number
        minimum: 0
        default: 0.0
  track:
    description: "Track mode (a capture without meshes): every frame's cage from the frame's observations and the previous frames (track)."
    type: object
    additionalProperties: false
    default: {}
    properties:
      samples:
        description: "Template vertices tracked in every frame (an evenly spread subsample; the cage moves the rest), or auto: 1500 with reconstructions, 3000 from silhouettes alone (only the samples on a rim see data). More is slower and steadier."
        oneOf:
          - type: integer
            minimum: 4
          - const: auto
        default: auto
      temporal_shape:
        description: "How much the cage's Laplacian prior keeps the previous frame's shape rather than the rest cage's, 0 to 1, or auto: 0.9 with reconstructions, 0.8 from silhouettes alone. Where nothing fixes the surface (along a reconstruction; off the rims, with silhouettes alone) the prior decides: the previous frame's shape follows the motion closer, the rest shape drifts less."
        oneOf:
          - type: number
            minimum: 0
            maximum: 1
          - const: auto
        default: auto
      reconstruction:
        description: "What the capture's reconstructions are. surface: points on the body with noise, holes and outliers (multi-view stereo, scans, meshes); visual_hull: the silhouettes' cones intersected, which contain the body and touch it only along the rims, so they only hold the tracked surface inside; auto: decided from the first frames against the silhouettes (a hull's points lie on the silhouettes' cones), and the summary says what was decided."
        enum: [auto, surface, visual_hull]
        default: auto
      loss_factor:
        description: "A frame whose data residual exceeds this multiple of the recent frames' median is lost: it is searched for again more widely (from the previous cage, with wider gates and the silhouettes weighted up), and not used to predict the next frames if it stays bad. A frame whose silhouettes disagree with the tracked mesh by 1% of their area more than the recent frames' is lost too."
        type: number
        exclusiveMinimum: 1
        default: 3.0
      silhouette_weight:
        description: "Weight of the silhouette terms (the tracked surface's rim against the observed contour in every camera) against a reconstruction's; 0 tracks from the reconstructions alone (the silhouettes still drop the reconstructions' points outside them and measure the fit). A capture without reconstructions is tracked from its silhouettes (or images and backgrounds) alone, which needs a weight above 0."
        type: number
        minimum: 0
        default: 1.0
      edge_prior:
        description: "Frames without a reconstruction: share of the cage prior's weight on every cage edge kept in its one-ring's frame, the rest on the rotation-aware Laplacian, 0 to 1. The Laplacian lets a limb's one-rings turn apart about its axis (a twist, which silhouettes do not see); the edges resist it. Frames with a reconstruction keep the Laplacian alone."
        type: number
        minimum: 0
        maximum: 1
        default: 1.0
      motion_gate:
        description: "Coarser coarse-to-fine levels go first (gates doubling, up to half the template's diagonal) until the first gate is this many times the largest miss of the recent frames' predictions (the tracked surface's largest distance from the prediction to the result), and one while there is no velocity yet; 0: the fixed levels alone. Faster motion or a lower frame rate makes the prediction miss by more than the fixed first gate, which then drops the matches of the limbs that moved most."
        type: number
        minimum: 0
        default: 2.0
      velocity:
        description: "Start every frame from a constant-velocity prediction of the cage (false: from the previous frame's cage)."
        type: boolean
        default: true
  score:
    description: The overlay pictures drawn with the scores (score).
    type: object
    additionalProperties: false
    default: {}
    properties:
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
  report:
    description: The report page, report/index.html (report).
    type: object
    additionalProperties: false
    default: {}
    properties:
      worst_views:
        description: Number of views (frame, camera) with the largest silhouette overlap error, at most one per frame, whose pictures (cage, wireframe, overlap) the report draws.
        type: integer
        minimum: 0
        default: 4
      accuracy_curve:
        description: "Fit mode only (a capture to track stops the run with a line saying so): measure the paper's Fig. 5, the fit's vertex error against the share of constrained vertices (1% to 100% and the run's own share), and show it in the report. At every share the constraints and the Laplacian weight are chosen as plan_fit chooses them with the fit block's settings (with fit.constraints_file, by fit.constraint_strategy), so on the frames it measures its row at the run's share is the run's own fit. An extra job (accuracy_curve, fit/accuracy_curve.json) that plans the fit once per share: off by default."
        type: boolean
        default: false
      accuracy_frames:
        description: "Frames, evenly spaced over the sequence, the accuracy curve fits and measures (all of them when the capture has no more): each is read once, and the errors are over them alone."
        type: integer
        minimum: 1
        default: 50
  player:
    description: The animation player page, report/player.html (player).
    type: object
    additionalProperties: false
    default: {}
    properties:
      images:
        description: "Embed the capture's images (downscaled JPEG) in report/player.html, so its view through each capture camera shows that camera's picture of the frame behind the mesh (downscaled by the player_pictures job, player/pictures.h5, beside the cage and the fit); false: a smaller page without them, and no player_pictures job."
        type: boolean
        default: true
      weights:
        description: "Weights of H kept per template vertex in report/player.html (16-bit; non-negative and fitted to the animation's cages, as the rig exports' are): fewer is smaller and faster to regenerate, with a larger regeneration error, which the page states."
        type: integer
        minimum: 1
        default: 16
  export:
    description: The exports of the cage animation in export/ (export; rebind writes a rebound mesh's in the same forms).
    type: object
    additionalProperties: false
    default: {}
    properties:
      sequence_format:
        description: "File format of the exported per-frame mesh and cage sequence (export/sequence/mesh_NNNN, cage_NNNN): ply (binary, float32; ~1 ms a 10k-vertex frame) or obj (text, every float64 digit; ~0.25 s a frame)."
        enum: [ply, obj]
        default: ply
      rig_weights:
        description: "Skin weights per template vertex in the rig exports (export/cage_rig.usda, export/cage_rig.glb: one joint per cage vertex), non-negative and fitted to the animation's cages: fewer is smaller and lighter for an engine, with a larger regeneration error, which the report states. glTF carries them as sets of four."
        type: integer
        minimum: 1
        default: 16
  rebind:
    description: Other meshes driven by the same cage (rebind).
    type: object
    additionalProperties: false
    default: {}
    properties:
      meshes:
        description: "Meshes (OBJ or PLY, paths inside the capture folder) to drive with the same cage: each gets its coordinates in the rig (harmonic: interpolated in the rig's tets, no new solve) and its animation in results/<capture>/rebind/<file name without extension>/ as cage_animation.h5, cage_animation.usd, cage_rig.usda and cage_rig.glb. Every vertex must be inside the rest cage."
        type: array
        items: {type: string}
        default: []
