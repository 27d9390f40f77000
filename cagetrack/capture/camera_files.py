"""Camera files: the capture's cameras YAML (schemas/cameras.schema.yaml) and MIT
``.pmat`` projection matrices.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import jsonschema
import numpy as np
import yaml

from cagetrack.capture.cameras import Camera
from cagetrack.errors import InputError
from cagetrack.io.atomic import write_text
from cagetrack.io.schemas import SCHEMA_DIR
from cagetrack.io.yamlio import load_yaml

_SCHEMA_PATH = SCHEMA_DIR / "cameras.schema.yaml"


def read_pmat(path: str | os.PathLike) -> np.ndarray:
    """Read an MIT-dataset ``Camera{n}.Pmat.cal`` file: 12 numbers, 3 rows of 4.

    Returns
    -------
    (3, 4) float64 projection matrix.

    Raises
    ------
    InputError
        If the file is missing or unreadable, or does not hold exactly 12 finite numbers.
    """
    path = Path(path)
    try:
        tokens = path.read_text(encoding="utf-8").split()
    except OSError as exc:
        raise InputError(path, f"cannot read projection matrix ({exc.strerror or exc})") \
            from None
    except UnicodeDecodeError:
        raise InputError(path, "not a text file") from None
    if len(tokens) != 12:
        raise InputError(path, f"expected 12 numbers (3 rows of 4), found {len(tokens)} "
                               "fields")
    try:
        P = np.array(tokens, dtype=np.float64).reshape(3, 4)
    except ValueError:
        bad = next(tok for tok in tokens if not _is_float(tok))
        raise InputError(path, f"not a number: {bad!r}") from None
    if not np.isfinite(P).all():
        raise InputError(path, "projection matrix has non-finite entries")
    return P


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


@functools.cache
def _validator() -> jsonschema.Draft202012Validator:
    schema = load_yaml(_SCHEMA_PATH.read_text(encoding="utf-8"))
    return jsonschema.Draft202012Validator(schema)


def read_cameras_file(path: str | os.PathLike) -> list[Camera]:
    """Read a cameras YAML file (``schemas/cameras.schema.yaml``).

    Returns
    -------
    list of Camera, in file order.

    Raises
    ------
    InputError
        One line naming the file and, for schema violations, the JSON path of the problem
        (e.g. ``$.cameras[1].K``): missing file, invalid YAML, schema violation, a rotation
        that is not orthonormal, non-positive image size, duplicate names.
    """
    path = Path(path)
    try:
        doc = load_yaml(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(path, f"cannot read cameras file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError(path, "not a text file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(path, f"invalid YAML{where}: {problem}") from None
    error = jsonschema.exceptions.best_match(_validator().iter_errors(doc))
    if error is not None:
        if error.validator in ("oneOf", "anyOf"):
            # jsonschema would print the whole instance; the schema's description says
            # what was expected.
            message = "expected: " + error.schema.get("description", "one of the alternatives")
        else:
            message = error.message
        message = " ".join(message.split())
        message = message if len(message) <= 240 else message[:237] + "..."
        raise InputError(path, f"{error.json_path}: {message}")
    cameras = []
    for i, entry in enumerate(doc["cameras"]):
        try:
            if "P" in entry:
                cam = Camera.from_projection(entry["P"], width=entry["width"],
                                             height=entry["height"], name=entry["name"])
            else:
                cam = Camera(name=entry["name"], K=entry["K"], R=entry["R"], t=entry["t"],
                             dist=entry.get("dist", ()), width=entry["width"],
                             height=entry["height"])
        except ValueError as exc:  # InputError included: its path is None here
            raise InputError(path, f"$.cameras[{i}]: {exc}") from None
        cameras.append(cam)
    _check_unique_names(cameras, path)
    return cameras


def write_cameras_file(path: str | os.PathLike, cameras: list[Camera]) -> None:
    """Write cameras atomically as YAML in the ``K``, ``R``, ``t``, ``dist`` form.

    Floats are written with ``repr`` precision, so reading the file back gives identical
    arrays.

    Raises
    ------
    ValueError
        If two cameras share a name.
    """
    _check_unique_names(cameras, None)
    entries = []
    for cam in cameras:
        entry = {"name": cam.name, "width": cam.width, "height": cam.height,
                 "K": cam.K.tolist(), "R": cam.R.tolist(), "t": cam.t.tolist()}
        if cam.dist.size:
            entry["dist"] = cam.dist.tolist()
        entries.append(entry)
    text = yaml.safe_dump({"format_version": 1, "cameras": entries}, sort_keys=False,
                          default_flow_style=None)
    write_text(path, text)


def _check_unique_names(cameras: list[Camera], path) -> None:
    names = [cam.name for cam in cameras]
    dup = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if dup is not None:
        raise InputError(path, f"duplicate camera name {dup!r}")

