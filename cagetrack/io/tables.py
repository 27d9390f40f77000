"""Metrics tables: plain CSV plus a JSON sidecar with format and version.

The columns of each table are declared in ``schemas/metrics.schema.yaml``. The CSV has
one header row and no comment lines, so spreadsheets and ``pandas.read_csv`` read it as
it is; the sidecar ``<table>.csv.json`` carries the format, its version and the row
count (which also catches a truncated table).
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import os
from pathlib import Path

from cagetrack import __version__
from cagetrack.errors import InputError
from cagetrack.io.atomic import write_text
from cagetrack.io.schemas import SCHEMA_DIR
from cagetrack.io.yamlio import load_yaml

SCHEMA_FILE = "metrics.schema.yaml"
_PARSE = {"int": int, "float": float, "str": str}


def _parse(text: str, column: dict):
    """A CSV cell as the column's type; an empty cell of a nullable column is None."""
    if text == "" and column.get("nullable"):
        return None
    return _PARSE[column["dtype"]](text)


@functools.cache
def _schema() -> dict:
    with open(SCHEMA_DIR / SCHEMA_FILE, encoding="utf-8") as fh:
        return load_yaml(fh)


def columns(fmt: str) -> list[str]:
    """Column names of table format ``fmt`` (``frame_metrics``, ``camera_metrics``), in order."""
    return [c["name"] for c in _table_spec(fmt)["columns"]]


def sidecar_path(path: str | os.PathLike) -> Path:
    """The sidecar of a table: ``metrics.csv`` -> ``metrics.csv.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def write_table(path: str | os.PathLike, fmt: str, rows: list[dict]) -> None:
    """Write rows as a CSV table of format ``fmt`` and its sidecar, each atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.csv`` file.
    fmt : str
        A table of ``schemas/metrics.schema.yaml``.
    rows : list of dict
        One dict per row with exactly the table's columns; ints, floats (finite) and
        strings as the schema declares. Floats are written with the shortest text that
        reads back to the same float64.

    Raises
    ------
    ValueError
        If a row's keys differ from the columns or a value breaks the schema.
    """
    spec = _table_spec(fmt)
    names = [c["name"] for c in spec["columns"]]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(names)
    for i, row in enumerate(rows):
        if list(row) != names:
            raise ValueError(f"{fmt} row {i}: columns must be {names}, got {list(row)}")
        values = [_checked_value(row[c["name"]], c, f"{fmt} row {i}") for c in spec["columns"]]
        writer.writerow(["" if v is None else v for v in values])
    write_text(path, buf.getvalue())
    sidecar = {"format": fmt, "format_version": _schema()["format_version"],
               "rows": len(rows), "schema": SCHEMA_FILE, "cagetrack_version": __version__}
    write_text(sidecar_path(path), json.dumps(sidecar, indent=2) + "\n")


def read_table(path: str | os.PathLike, fmt: str) -> list[dict]:
    """Read a table written by :func:`write_table`, checking it against its schema.

    Returns
    -------
    list of dict
        One per row, values converted to int, float or str as declared.

    Raises
    ------
    InputError
        Naming the file: a missing or malformed sidecar, another format or version, a
        header that is not the schema's, a row count that differs from the sidecar's, or
        a value that does not parse or breaks a minimum.
    """
    path = Path(path)
    spec = _table_spec(fmt)
    side = sidecar_path(path)
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(side, f"cannot read the table's sidecar ({exc})") from None
    version = _schema()["format_version"]
    if meta.get("format") != fmt or meta.get("format_version") != version:
        raise InputError(side, f"is format {meta.get('format')!r} version "
                               f"{meta.get('format_version')!r}, expected {fmt!r} "
                               f"version {version}")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            records = list(csv.reader(fh))
    except OSError as exc:
        raise InputError(path, f"cannot read table ({exc.strerror or exc})") from None
    names = [c["name"] for c in spec["columns"]]
    if not records or records[0] != names:
        raise InputError(path, f"header must be {','.join(names)}, got "
                               f"{','.join(records[0]) if records else 'an empty file'}")
    body = records[1:]
    if len(body) != meta.get("rows"):
        raise InputError(path, f"has {len(body)} rows, its sidecar says {meta.get('rows')}")
    rows = []
    for line, record in enumerate(body, start=2):
        if len(record) != len(names):
            raise InputError(path, f"line {line}: {len(record)} fields, expected {len(names)}")
        try:
            rows.append({c["name"]: _checked_value(_parse(text, c), c, f"line {line}")
                         for c, text in zip(spec["columns"], record)})
        except ValueError as exc:
            raise InputError(path, f"line {line}: {exc}") from None
    return rows


def _table_spec(fmt: str) -> dict:
    tables = _schema()["tables"]
    if fmt not in tables:
        raise ValueError(f"unknown table format {fmt!r} (known: {', '.join(tables)})")
    return tables[fmt]


def _checked_value(value, column: dict, where: str):
    """``value`` as the column's type, or ValueError naming the column."""
    name, dtype = column["name"], column["dtype"]
    if value is None:
        if column.get("nullable"):
            return None
        raise ValueError(f"{where}: {name} must have a value")
    if dtype == "str":
        return str(value)
    if dtype == "int":
        if isinstance(value, bool) or int(value) != value:
            raise ValueError(f"{where}: {name} must be an integer, got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{where}: {name} must be finite, got {value!r}")
    if "minimum" in column and value < column["minimum"]:
        raise ValueError(f"{where}: {name} must be >= {column['minimum']}, got {value!r}")
    return value
