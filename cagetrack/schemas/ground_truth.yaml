# Layout of results/<capture>/ground_truth.h5, written by stages/check_truth.py.
format: ground_truth
format_version: 1
description: A track capture's ground truth (registered meshes, used only for scoring), checked against the template.
attributes:
  format: {description: "always 'ground_truth'"}
  format_version: {description: "integer; this layout is version 1"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
datasets:
  frames: {shape: [F], dtype: int, description: "frame numbers"}
  vertices: {shape: [F, m, 3], dtype: float, description: "each frame's vertex positions, in correspondence with the template, scene units"}
