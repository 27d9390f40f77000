# Layout of results/<capture>/fit/cages_<chunk>.h5, written by stages/fit.py.
format: cages
format_version: 1
description: Fitted cage positions for a chunk of consecutive frames.
attributes:
  format: {description: "always 'cages'"}
  format_version: {description: "integer; this layout is version 1"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
  parameters: {description: "JSON object: how the cages were fitted (solver parameters)"}
datasets:
  frames: {shape: [F], dtype: int, description: "frame numbers"}
  cages: {shape: [F, n, 3], dtype: float, description: "cage vertex positions per frame, scene units"}
