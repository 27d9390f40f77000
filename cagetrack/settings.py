"""The workflow's settings, from their one home: ``schemas/config.schema.yaml``.

The schema holds every setting's type, allowed values, default and user-facing meaning.
``config/config.yaml``, the README's settings table and the stage scripts' argument
defaults derive from it (the tests check that they agree).
"""

from __future__ import annotations

import functools

import jsonschema
import yaml

from cagetrack.errors import InputError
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


def check_config(config: dict) -> None:
    """Validate a workflow config against the schema, with a one-line error.

    Booleans given as the text ``true`` / ``false`` (``--config key=false``) are turned
    into booleans in place first.

    Raises
    ------
    InputError
        ``setting <key>: <problem>; allowed: <what the schema allows>``, for the first
        bad key in schema order (an unknown key names the known ones' file).
    """
    props = schema()["properties"]
    # --config key=false arrives as the string "false": read it as YAML would.
    for key, spec in props.items():
        if spec.get("type") == "boolean" and str(config.get(key)).lower() in ("true", "false"):
            config[key] = str(config[key]).lower() == "true"
    unknown = [key for key in config if key not in props]
    if unknown:
        raise InputError(f"setting {unknown[0]}", "unknown setting (the settings are the keys "
                                                  "of config/config.yaml)")
    errors = jsonschema.Draft202012Validator(schema()).iter_errors(config)
    order = list(props)
    for err in sorted(errors, key=lambda e: order.index(e.absolute_path[0])
                      if e.absolute_path else -1):
        key = err.absolute_path[0]
        raise InputError(f"setting {key}", f"got {config[key]!r}; allowed: "
                                           f"{_allowed(props[key])}")


def _allowed(spec: dict) -> str:
    """What a setting's schema allows, in words: ``one of harmonic, mean_value``."""
    if "enum" in spec:
        return "one of " + ", ".join(str(v) for v in spec["enum"])
    if "const" in spec:
        return repr(spec["const"])
    if "oneOf" in spec:
        return " or ".join(_allowed(s) for s in spec["oneOf"])
    kinds = spec.get("type")
    kinds = kinds if isinstance(kinds, list) else [kinds]
    words = {"integer": "an integer", "number": "a number", "string": "a string",
             "boolean": "true or false", "array": "a list", "null": "null"}
    text = " or ".join(words.get(k, str(k)) for k in kinds)
    bounds = [f"{op} {spec[k]}" for k, op in (("minimum", ">="), ("exclusiveMinimum", ">"),
                                              ("maximum", "<="), ("exclusiveMaximum", "<"))
              if k in spec]
    return text + (" " + " and ".join(bounds) if bounds else "")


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
