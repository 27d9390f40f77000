# Columns of cagetrack's metrics tables: results/<capture>/metrics.csv (frame_metrics),
# results/<capture>/camera_metrics.csv (camera_metrics), and the per-chunk
# scores/<chunk>/frames.csv and cameras.csv they are gathered from.
#
# A table is plain CSV (RFC 4180: comma-separated, one header row with the column names
# in the order below, '.' decimal point, no comment lines), so any CSV reader takes it
# as it is. Its format and version live in a sidecar JSON file beside it, named after
# the table with ".json" appended (metrics.csv -> metrics.csv.json):
#
#   {"format": "frame_metrics", "format_version": 1, "rows": 175,
#    "schema": "metrics.schema.yaml", "cagetrack_version": "0.1.0"}
#
# cagetrack.io.tables.read_table checks the sidecar, the header, the row count and every
# value against this file. Errors are against the capture's input frames (fit mode) or
# its ground truth (track mode); lengths are in the capture's units. dtype: int, float
# (finite) or str; a nullable column may be empty (a tracked capture without ground truth
# has no vertex errors). Version 2 made rms_error and max_error nullable; version 3 added
# tracking_misfit.
format_version: 3
tables:
  frame_metrics:
    description: One row per frame, in frame order.
    columns:
      - {name: frame, dtype: int, description: Frame number.}
      - {name: rms_error, dtype: float, minimum: 0, unit: scene units, nullable: true,
         description: "Root mean square vertex distance, regenerated against the frame's mesh (fit) or ground truth (track); empty without either."}
      - {name: max_error, dtype: float, minimum: 0, unit: scene units, nullable: true,
         description: Largest vertex distance; empty like rms_error.}
      - {name: edge_length_variation, dtype: float, minimum: 0,
         description: "Mean over edges of |l - l*| / l* (the paper's Fig. 6); l* from the frame's mesh, or the template without one."}
      - {name: volume_variation, dtype: float,
         description: "(V - V*) / V*, signed: negative when the regenerated mesh shrinks."}
      - {name: silhouette_overlap_error, dtype: float, minimum: 0,
         description: "Mean over cameras of |observed XOR rendered| / |observed|."}
      - {name: silhouette_overlap_error_max, dtype: float, minimum: 0,
         description: The same in the frame's worst camera.}
      - {name: tracking_misfit, dtype: float, minimum: 0, nullable: true,
         description: "Track mode: the tracker's own measure of the frame's fit, without ground truth: the mean over cameras of the share of the observed silhouette where it and the tracked mesh's disagree by more than a few cells of a coarse grid (cagetrack.track.monitor); empty in fit mode and in the score stage's own tables."}
  camera_metrics:
    description: One row per frame and camera, frames in order, cameras in capture order.
    columns:
      - {name: frame, dtype: int, description: Frame number.}
      - {name: camera, dtype: str, description: Camera name.}
      - {name: silhouette_overlap_error, dtype: float, minimum: 0,
         description: "|observed XOR rendered| / |observed|; 0 is a perfect match."}
      - {name: observed_pixels, dtype: int, minimum: 1, unit: pixels,
         description: Area of the capture's silhouette.}
      - {name: rendered_pixels, dtype: int, minimum: 0, unit: pixels,
         description: Area of the regenerated mesh's rasterized silhouette.}
      - {name: missing_pixels, dtype: int, minimum: 0, unit: pixels,
         description: "Observed but not rendered (red in the overlap overlays)."}
      - {name: extra_pixels, dtype: int, minimum: 0, unit: pixels,
         description: "Rendered but not observed (blue in the overlap overlays)."}
