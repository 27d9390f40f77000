"""JSON documents: written atomically and indented, read with one-line errors."""

from __future__ import annotations

import json

from cagetrack.errors import InputError
from cagetrack.io.atomic import write_text


def write_json(path, value) -> None:
    """Write a JSON document atomically, indented for people."""
    write_text(path, json.dumps(value, indent=2, sort_keys=False) + "\n")


def read_json(path) -> dict:
    """Read a JSON document, with a one-line error naming the file."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(path, f"cannot read JSON ({exc})") from None

