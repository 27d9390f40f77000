# Layout of results/<capture>/export/cage_animation.h5, written by stages/export.py.
format: cage_animation
format_version: 2
description: >
  The compact, reusable result: the rig and the per-frame cage positions. Frame
  frames[k]'s mesh has vertices H @ cages[k] and triangles template/faces (0-based,
  counter-clockwise seen from outside). Read it with cagetrack.export.animation.read_animation, or
  any HDF5 reader. Version 2 added the units and up attributes.
attributes:
  format: {description: "always 'cage_animation'"}
  format_version: {description: "integer; this layout is version 2"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
  fps: {description: "frame rate, frames per second"}
  capture: {description: "capture name"}
  units: {description: "length unit of all positions, e.g. m"}
  up: {description: "world up axis: x, y or z"}
datasets:
  H: {shape: [m, n], dtype: float32, description: "harmonic coordinates, gzip-compressed"}
  cage/faces: {shape: [k, 3], dtype: int, description: "cage triangles"}
  cage/rest: {shape: [n, 3], dtype: float, description: "rest cage, scene units"}
  template/faces: {shape: [f, 3], dtype: int, description: "template triangles"}
  frames: {shape: [F], dtype: int, description: "frame numbers"}
  cages: {shape: [F, n, 3], dtype: float32, description: "cage positions per frame, scene units"}
