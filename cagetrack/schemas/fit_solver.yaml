# Layout of results/<capture>/fit/solver.h5, written by stages/plan_fit.py (cagetrack.fit).
format: fit_solver
format_version: 1
description: >
  The paper's eq. 3 solved once for fixed constraints: the cage of a frame is
  offset + matrix @ v_S, where v_S are that frame's positions of the template vertices
  listed in `constraints`. With rotation-aware differential coordinates the cage is
  delta_map @ delta' + matrix @ v_S, delta' being `delta` rotated per cage vertex by its
  one-ring's rotation (from `cage/vertices` and `cage/faces`); with a robust loss each
  frame re-solves normal_matrix re-weighted in the rows `weights_s` of the down-weighted
  constraints. Scene units throughout.
attributes:
  format: {description: "always 'fit_solver'"}
  format_version: {description: "integer; this layout is version 1"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
  parameters: {description: "JSON object: constraint_fraction (requested, or s / m for an explicit list), constraints (s), seed, strategy (random, even, explicit), laplacian_weight (scale-free, the value used), weight_choice (fixed, heldout or loo), weight_search (when heldout or loo: calibration_frames, candidates, heldout_rms or loo_rms), weight_effective, options (rotations, loss, huber_threshold, iterations, temporal_weight)"}
datasets:
  constraints: {shape: [s], dtype: int, description: "sorted indices of the constrained template vertices"}
  matrix: {shape: [n, s], dtype: float, description: "P, maps constraint positions to cage positions"}
  offset: {shape: [n, 3], dtype: float, description: "delta_map @ delta: cage positions for all-zero constraints"}
  delta_map: {shape: [n, n], dtype: float, description: "D, maps (rotated) differential coordinates to cage positions"}
  delta: {shape: [n, 3], dtype: float, description: "rest differential coordinates L @ cage/vertices"}
  weights_s: {shape: [s, n], dtype: float, description: "H_S, the rows of H of the constrained vertices"}
  normal_matrix: {shape: [n, n], dtype: float, description: "w L^T L + H_S^T H_S, the unweighted normal matrix"}
  cage/vertices: {shape: [n, 3], dtype: float, description: "rest cage positions"}
  cage/faces: {shape: [k, 3], dtype: int, description: "cage triangles, zero-based, outward"}
