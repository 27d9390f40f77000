# Layout of results/<capture>/cage/tetmesh.h5, written by stages/prepare_cage.py.
format: tetmesh
format_version: 1
description: >
  Tetrahedral mesh of the cage interior (fTetWild), positively oriented, with its
  boundary vertices snapped onto the cage and, for each, the cage face and barycentric
  coordinates it lies at (the Dirichlet data of the harmonic coordinates).
attributes:
  format: {description: "always 'tetmesh'"}
  format_version: {description: "integer; this layout is version 1"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
  max_snap: {description: "largest distance a boundary vertex moved onto the cage, scene units"}
  parameters: {description: "JSON object: edge_length (final, fraction of the cage diagonal), refinements (red refinements after fTetWild), stop_energy (fTetWild AMIPS target)"}
datasets:
  vertices: {shape: [p, 3], dtype: float, description: "tet vertex positions, scene units"}
  tets: {shape: [t, 4], dtype: int, description: "tetrahedra, positively oriented"}
  boundary: {shape: [b], dtype: int, description: "indices of boundary vertices"}
  boundary_face: {shape: [b], dtype: int, description: "cage face of each boundary vertex"}
  boundary_bary: {shape: [b, 3], dtype: float, description: "barycentric coordinates in that face"}
