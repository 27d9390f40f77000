"""HDF5 files of cagetrack: atomic writing, format versions and layout checks.

Every file carries ``format``, ``format_version`` and ``cagetrack_version`` attributes at
its root; its layout (datasets, shapes, dtypes) is declared in ``schemas/<format>.yaml``
and checked by :func:`check_layout` on reading, so a reader fails with one clear line on
a file of another kind or version instead of deep inside the math.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cagetrack import __version__
from cagetrack.errors import InputError
from cagetrack.io.atomic import atomic_path
from cagetrack.io.schemas import SCHEMA_DIR
from cagetrack.io.yamlio import load_yaml

if TYPE_CHECKING:
    import h5py


@functools.cache
def _h5py():
    """h5py, imported when a file is first opened: a stage that may read one (the score
    stage, a track capture's ground truth) does not pay its import otherwise."""
    return importlib.import_module("h5py")


@contextmanager
def create(path: str | os.PathLike, fmt: str, version: int) -> Iterator[h5py.File]:
    """Open a new HDF5 file for writing under a temporary name; rename on success."""
    with atomic_path(path) as tmp:
        with _h5py().File(tmp, "w") as f:
            f.attrs["format"] = fmt
            f.attrs["format_version"] = version
            f.attrs["cagetrack_version"] = __version__
            yield f


def open_checked(path: str | os.PathLike, fmt: str) -> h5py.File:
    """Open an HDF5 file for reading, checking its format, version and layout."""
    path = Path(path)
    try:
        f = _h5py().File(path, "r")
    except OSError as exc:
        raise InputError(path, f"cannot open HDF5 file ({exc})") from None
    try:
        check_layout(f, fmt, path)
    except BaseException:
        f.close()
        raise
    return f


def load_schema(fmt: str) -> dict:
    """The layout declared in ``schemas/<fmt>.yaml``."""
    with open(SCHEMA_DIR / f"{fmt}.yaml", encoding="utf-8") as fh:
        return load_yaml(fh)


def check_layout(f: h5py.File, fmt: str, path: str | os.PathLike) -> None:
    """Check an open file against ``schemas/<fmt>.yaml``.

    Symbolic dimensions (``m``, ``n``, ...) must agree across datasets; ``dtype`` names a
    numpy kind (``float``, ``int``) or a precise dtype.
    """
    schema = load_schema(fmt)
    got = f.attrs.get("format")
    if got != fmt:
        raise InputError(path, f"is a {got!r} file, expected {fmt!r}")
    version = int(f.attrs.get("format_version", -1))
    if version != schema["format_version"]:
        raise InputError(path, f"format version {version} is not supported "
                               f"(this cagetrack reads version {schema['format_version']})")
    for name in schema.get("attributes", {}):
        if name not in f.attrs:
            raise InputError(path, f"missing attribute {name!r}")
    dims: dict[str, int] = {}
    for name, spec in schema.get("datasets", {}).items():
        if name not in f:
            if spec.get("optional"):
                continue
            raise InputError(path, f"missing dataset {name!r}")
        ds = f[name]
        kind = spec["dtype"]
        ok = (np.issubdtype(ds.dtype, np.floating) if kind == "float" else
              np.issubdtype(ds.dtype, np.integer) if kind == "int" else
              ds.dtype == np.dtype(kind))
        if not ok:
            raise InputError(path, f"dataset {name!r} has dtype {ds.dtype}, expected {kind}")
        shape = spec["shape"]
        if len(shape) != ds.ndim:
            raise InputError(path, f"dataset {name!r} has shape {ds.shape}, "
                                   f"expected {tuple(shape)}")
        for sym, size in zip(shape, ds.shape):
            if isinstance(sym, int):
                expected = sym
            else:
                expected = dims.setdefault(sym, size)
            if size != expected:
                raise InputError(path, f"dataset {name!r} has shape {ds.shape}, expected "
                                       f"{tuple(shape)} with {sym} = {expected}")


def put_json(f: h5py.File, name: str, value) -> None:
    """Store a JSON-serializable value as a string attribute."""
    f.attrs[name] = json.dumps(value, sort_keys=True)


def get_json(f: h5py.File, name: str):
    """Read back a value stored by :func:`put_json`."""
    return json.loads(f.attrs[name])
