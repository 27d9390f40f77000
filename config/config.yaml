# cagetrack settings: a few top-level keys and one block per stage. Override a top-level
# key with `snakemake --config key=value`, a key of a block with
# `snakemake --config 'block={key: value}'` (the block's other keys keep these values).
# Their one home is cagetrack/schemas/config.schema.yaml (types, allowed values, defaults,
# meaning); the tests check that this file holds exactly its defaults.
capture: synthetic          # "synthetic" (the embedded default) or a capture folder
frames_per_job: 25          # frames per fit / track / regenerate / score job
cage:                       # a generated cage (the capture has none)
  vertices: 141             # target size (the paper's 141)
  clearance: 0.005          # least template-to-cage distance, fraction of the diagonal
  from_motion: true         # spend the cage's vertices where the motion is least rigid
  reference: auto           # build it around: template, or auto (the frame whose limbs touch least)
tets:                       # the cage's interior as tets (harmonic coordinates only)
  edge_length: 0.02         # tet edge length, fraction of the cage's diagonal
  refinements: 1            # fTetWild meshes 2^this coarser, then each tet is split in 8
  stop_energy: 10.0         # fTetWild's tet quality target (larger: faster, worse tets)
rig:
  coordinates: harmonic     # generalized barycentric coordinates: harmonic, mean_value
  solver: cholespy          # sparse factorization of the harmonic solve
fit:                        # fit mode: meshes in correspondence
  constraint_fraction: 0.05 # share of template vertices constrained (the paper's Fig. 7)
  constraint_strategy: adaptive  # random (the paper), even, or adaptive: a tenth where the fit is worst
  constraints_file: null    # explicit constrained vertex indices (overrides the two above)
  seed: 0                   # seed of the random constraint choice
  laplacian_weight: auto    # scale-free weight of the cage Laplacian term of eq. 3, or auto
  calibration_frames: 8     # frames (evenly spaced) the automatic weight is chosen on
  rotations: true           # rotate each cage vertex's differential coordinate per frame
  loss: l2                  # l2 (the paper) or huber (robust to outlier constraints)
  huber_threshold: 4.0      # huber: residuals beyond this many robust sigmas are down-weighted
  iterations: 1             # refinement passes per frame (rotations, huber reweighting)
  temporal_weight: 0.0      # smoothing of the cage trajectories over time (0 = off)
track:                      # track mode: no meshes, the cage from the observations
  samples: auto             # template vertices tracked per frame (1500 / 3000 alone)
  temporal_shape: auto      # share of the previous frame's shape in the prior
  reconstruction: auto      # the reconstructions are a surface, a visual_hull, or auto
  loss_factor: 3.0          # residual jump (x recent median) that marks a frame lost
  silhouette_weight: 1.0    # weight of the silhouettes' rim terms (0: reconstructions only)
  edge_prior: 1.0           # no reconstructions: share of the prior on the cage's edges
  motion_gate: 2.0          # first gate >= this x the recent prediction misses (0: fixed levels)
  velocity: true            # constant-velocity prediction of each frame
score:
  overlay_frames: 3         # frames (evenly spaced) drawn as overlays in the overlay cameras
  overlay_cameras: all      # "all" or a list of camera names, e.g. ["1", "5"]
report:
  worst_views: 4            # worst views (one per frame) whose pictures the report draws
  accuracy_curve: false     # fit mode: the error against the share of constraints (Fig. 5)
  accuracy_frames: 50       # frames (evenly spaced) the accuracy curve is measured on
player:
  images: true              # embed the camera images in the player page
  weights: 16               # weights of H kept per vertex in the player page
export:
  sequence_format: ply      # exported mesh / cage sequence: ply, or obj (slower)
  rig_weights: 16           # skin weights per vertex in the rig exports (USD, glTF)
rebind:
  meshes: []                # other meshes in the capture folder to drive with the cage
