"""The workflow's settings, from their one home: ``schemas/config.schema.yaml``.

The schema holds every setting's type, allowed values, default and user-facing meaning.
``config/config.yaml``, the README's settings table and the stage scripts' argument
defaults derive from it (the tests check that they agree).
"""

from __future__ import annotations

import functools

import yaml

from cagetrack.io.h5store import SCHEMA_DIR

SCHEMA_FILE = "config.schema.yaml"


@functools.cache
def schema() -> dict:
    """The config schema as a dict (JSON Schema, draft 2020-12)."""
    with open(SCHEMA_DIR / SCHEMA_FILE, encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def defaults() -> dict:
    """``{key: default}`` for every setting, in the schema's order."""
    return {key: spec["default"] for key, spec in schema()["properties"].items()}


def default(key: str):
    """The default of one setting; KeyError names an unknown key."""
    return schema()["properties"][key]["default"]


def _cell(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    return f"`{value}`" if isinstance(value, str) else str(value)


def markdown_table() -> str:
    """The README's settings table: key, default and meaning of every setting."""
    rows = ["| key | default | meaning |", "|---|---|---|"]
    for key, spec in schema()["properties"].items():
        meaning = " ".join(spec["description"].split()).replace("|", "\\|")
        rows.append(f"| `{key}` | {_cell(spec['default'])} | {meaning} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":   # python -m cagetrack.settings: the README's table
    print(markdown_table(), end="")
