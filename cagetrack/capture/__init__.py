"""A capture folder: capture.yaml, cameras, the frames and their files, silhouettes.

May import: cagetrack.errors, io, geom, settings, resources.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "camera_files": ["read_cameras_file", "read_pmat", "write_cameras_file"],
    "cameras": ["Camera", "check_in_front"],
    "folder": [
        "MANIFEST", "Capture", "capture_name", "frame_files", "load_capture", "missing_files",
    ],
    "frames": [
        "chunked", "evenly_spaced", "evenly_spaced_indices", "format_frames", "parse_frames",
    ],
    "masks": ["read_observed"],
    "observations": ["read_observation"],
    "silhouettes": ["extract_silhouette"],
    "truth_store": ["read_truth", "write_truth"],
    "validate": [
        "check_camera_names", "check_cameras_see", "check_corresponding", "check_files_exist",
        "check_frame_files", "check_images", "check_paths", "check_reconstructions",
        "corresponding_meshes",
        "degenerate_edge_count", "degenerate_edge_warning", "load_checked_cameras",
    ],
})
