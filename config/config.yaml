# cagetrack settings; each can be overridden with `snakemake --config key=value`.
# Their one home is cagetrack/schemas/config.schema.yaml (types, allowed values, defaults,
# meaning); the tests check that this file holds exactly its defaults.
capture: synthetic          # "synthetic" (the embedded default) or a capture folder
cage_vertices: 141          # target size of a generated cage (the paper's 141)
cage_clearance: 0.005       # least template-to-cage distance, fraction of the diagonal
cage_from_motion: true      # spend the cage's vertices where the motion is least rigid
cage_reference: auto        # build the cage around: template, or auto (the frame whose limbs touch least)
tet_edge_length: 0.02       # tet edge length, fraction of the cage's diagonal
tet_refinements: 1          # fTetWild meshes 2^this coarser, then each tet is split in 8
tet_stop_energy: 10         # fTetWild's tet quality target (larger: faster, worse tets)
coordinates: harmonic       # generalized barycentric coordinates: harmonic, mean_value
solver: cholespy            # sparse factorization of the harmonic solve
constraint_fraction: 0.05   # share of template vertices constrained (the paper's Fig. 7)
constraint_strategy: adaptive # random (the paper), even, or adaptive: a tenth where the fit is worst
fit_rotations: true         # rotate each cage vertex's differential coordinate per frame
fit_loss: l2                # l2 (the paper) or huber (robust to outlier constraints)
laplacian_weight: auto      # scale-free weight of the cage Laplacian term of eq. 3, or auto
weight_calibration_frames: 8  # frames (evenly spaced) the automatic weight is chosen on
fit_huber_threshold: 4.0    # huber: residuals beyond this many robust sigmas are down-weighted
fit_iterations: 1           # refinement passes per frame (rotations, huber reweighting)
fit_temporal_weight: 0.0    # smoothing of the cage trajectories over time (0 = off)
constraints_file: null      # explicit constrained vertex indices (overrides the two above)
seed: 0                     # seed of the random constraint choice
frames_per_job: 25          # frames per fit / regenerate / score job
overlay_frames: 3           # frames (evenly spaced) drawn as overlays in the overlay cameras
overlay_cameras: all        # "all" or a list of camera names, e.g. ["1", "5"]
report_worst_views: 4       # worst views (one per frame) whose pictures the report draws
sequence_format: ply        # exported mesh / cage sequence: ply, or obj (slower)
rig_weights: 16             # skin weights per vertex in the rig exports (USD, glTF)
rebind_meshes: []           # other meshes in the capture folder to drive with the cage
player_images: true         # embed the camera images in the player page
player_weights: 16          # weights of H kept per vertex in the player page
track_samples: 1500         # track mode: template vertices tracked per frame
track_temporal_shape: auto  # track mode: share of the previous frame's shape in the prior
track_reconstruction: auto  # track mode: the reconstructions are a surface, a visual_hull, or auto
track_loss_factor: 3.0      # track mode: residual jump (x recent median) that marks a frame lost
track_silhouette_weight: 1.0 # track mode: weight of the silhouettes' rim terms (0: reconstructions only)
track_edge_prior: 1.0       # track mode, no reconstructions: share of the prior on the cage's edges
track_motion_gate: 2.0      # track mode: first gate >= this x the recent prediction misses (0: fixed levels)
track_velocity: true        # track mode: constant-velocity prediction of each frame
