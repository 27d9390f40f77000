"""Files: atomic writes, JSON, meshes (OBJ/PLY), images, HDF5 with checked layouts,
CSV tables with schema sidecars, dataset manifests, YAML.

May import: cagetrack.errors only.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "ahead": ["read_ahead"],
    "atomic": ["atomic_path", "write_bytes", "write_text"],
    "h5store": ["get_json", "open_checked"],
    "images": ["check_image", "read_image", "read_mask", "write_image"],
    "jsonio": ["read_json", "write_json"],
    "manifest": ["folder_digest", "load_manifest", "verify"],
    "meshio": ["read_mesh", "write_mesh"],
    "pointcloud": ["read_points", "write_points"],
    "schemas": ["SCHEMA_DIR"],
    "tables": ["columns", "read_table", "sidecar_path", "write_table"],
    "yamlio": ["load_yaml"],
})
