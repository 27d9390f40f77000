# Layout of results/<capture>/player/pictures.h5, written by stages/player_pictures.py and
# read by stages/player.py (cagetrack.report.pictures).
format: player_pictures
format_version: 1
description: Every frame's picture of every capture camera, downscaled to the size the player page shows it, stored losslessly as PNG.
attributes:
  format: {description: "always 'player_pictures'"}
  format_version: {description: "integer; this layout is version 1"}
  cagetrack_version: {description: "version of cagetrack that wrote the file"}
  image_width: {description: "integer; the width, pixels, the pictures were made for: a camera's images are scaled to it (never enlarged), the height alike, rounded"}
datasets:
  frames: {shape: [F], dtype: int, description: "frame numbers"}
  cameras: {shape: [C], dtype: object, description: "camera names, in the order of the cameras file"}
  sizes: {shape: [C, 2], dtype: int, description: "each camera's pictures' width and height, pixels"}
  png: {shape: [C, F], dtype: object, description: "variable-length uint8: each camera's picture of each frame as a PNG file (8-bit RGB or grey, area-interpolated from the image)"}
