"""Where the package's schemas are: ``cagetrack/schemas/`` (file layouts, the capture
manifest, the config), without importing any of their readers."""

from pathlib import Path

SCHEMA_DIR = Path(__file__).resolve().parent.parent / "schemas"
