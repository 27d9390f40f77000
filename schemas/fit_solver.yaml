# Layout of results/<capture>/fit/solver.h5, written by stages/plan_fit.py (cagetrack.fit).
format: fit_solver
format_version: 1
description: >
  The paper's eq. 3 solved once for fixed constraints: the cage of a frame is
  offset + matrix @ v_S, where v_S are that frame's positions of the template vertices
  listed in `constraints`.
attributes:
  format: {description: "always 'fit_solver'"}
  format_version: {description: "integer; this layout is version 1"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
  parameters: {description: "JSON object: constraint_fraction, seed, strategy, laplacian_weight, weight_effective"}
datasets:
  constraints: {shape: [s], dtype: int, description: "sorted indices of the constrained template vertices"}
  matrix: {shape: [n, s], dtype: float, description: "P, maps constraint positions to cage positions"}
  offset: {shape: [n, 3], dtype: float, description: "cage positions for all-zero constraints (scene units)"}
