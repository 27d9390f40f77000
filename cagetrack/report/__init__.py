"""The run's summary (summary.json), the HTML report and the browser player.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords, fit,
score, cage, rig.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "datauri": ["data_uri", "jpeg_data_uri"],
    "gather": [
        "accuracy_figures", "read_scores", "stage_timings", "tracking_parameters",
        "worst_view_pictures",
    ],
    "page": ["SECTIONS", "render_figures", "render_report"],
    "pictures": ["PictureFile", "write_pictures"],
    "player": ["FORMAT", "FORMAT_VERSION", "write_player"],
    "player_views": ["IMAGE_WIDTH", "camera_clip_matrix", "downscaled", "shown_size",
                     "subject_rect"],
    "player_weights": [
        "compress_weights", "compressed_positions", "regeneration_error", "vertex_positions",
    ],
    "plots": ["accuracy_plot", "metric_plots", "view_grid", "view_heatmap"],
    "summary": [
        "benchmark_stats", "overall_error", "summarize", "validate_summary", "worst_views",
    ],
})
