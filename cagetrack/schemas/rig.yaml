# Layout of results/<capture>/rig/rig.h5, written by stages/rig.py (cagetrack.rig.store).
# Checked on every read by cagetrack.io.h5store.check_layout.
format: rig
format_version: 1
description: >
  Harmonic coordinates of the template mesh in its cage, and the cage's cotangent
  Laplacian: everything the fit and regenerate stages need. Positions are in the
  capture's scene units. Template vertex i = sum_k H[i, k] * cage vertex k (paper eq. 2).
attributes:
  format: {description: "always 'rig'"}
  format_version: {description: "integer; this layout is version 1"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
  parameters: {description: "JSON object: coordinates, solver, tet edge length, cage source"}
  checks: {description: "JSON object: max_row_sum_error, linear_precision_error (scene units), linear_precision_error_pct_diag, min_weight, cage_interpolation_error, template_vertices_outside_tets, tet_vertices, tets, max_boundary_snap"}
datasets:
  H: {shape: [m, n], dtype: float, description: "weight matrix, rows = template vertices, float64, chunked by rows. float64 keeps the stored checks (row sums to 1e-15) true for any reader; the regenerate stage casts it to float32, which measured no loss (crane subspace optimum 0.283 % RMS, 7.11 cm max with either)"}
  cage/vertices: {shape: [n, 3], dtype: float, description: "rest cage positions"}
  cage/faces: {shape: [k, 3], dtype: int, description: "cage triangles, zero-based, outward"}
  cage/delta: {shape: [n, 3], dtype: float, description: "differential coordinates L @ cage/vertices"}
  cage/laplacian/data: {shape: [nnz], dtype: float, description: "CSR values of the (n, n) cotangent Laplacian"}
  cage/laplacian/indices: {shape: [nnz], dtype: int, description: "CSR column indices"}
  cage/laplacian/indptr: {shape: [np1], dtype: int, description: "CSR row pointers, length n + 1"}
  template/vertices: {shape: [m, 3], dtype: float, description: "template (rest pose) positions"}
  template/faces: {shape: [f, 3], dtype: int, description: "template triangles, zero-based"}
  tets/weights: {shape: [p, n], dtype: float, optional: true, description: "harmonic coordinates only: the coordinates at the p vertices of cage/tetmesh.h5, float64, chunked by rows; H is their linear interpolation at the template vertices, and a rebound mesh's coordinates are interpolated the same way. Absent for mean value coordinates (and in rigs written before it was added: rerun the rig stage to rebind with them)"}
