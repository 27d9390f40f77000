"""Scoring: 3-D errors against the input frames, silhouette overlap in every camera,
overlays of the views.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "metrics": ["shape_errors"],
    "overlap": ["overlap_error", "overlap_overlay", "wireframe_overlay"],
    "overlays": [
        "crop_box", "find_overlays", "overlay_name", "parse_overlay_name", "view_overlays",
    ],
    "scoring": [
        "compare_silhouettes", "draw_view", "mask_box", "render_silhouette", "render_window",
        "score_frames",
    ],
})
