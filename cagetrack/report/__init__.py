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
    "player": [
        "FORMAT", "FORMAT_VERSION", "camera_clip_matrix", "compress_weights",
        "compressed_positions", "regeneration_error", "subject_rect", "vertex_positions",
        "write_player",
    ],
    "plots": ["accuracy_plot", "metric_plots", "view_grid", "view_heatmap"],
    "summary": [
        "benchmark_stats", "overall_error", "summarize", "validate_summary", "worst_views",
    ],
})
