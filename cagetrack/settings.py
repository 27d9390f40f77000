"""The workflow's settings, from their one home: ``schemas/config.schema.yaml``.

The schema holds every setting's type, allowed values, default and user-facing meaning:
a few top-level keys (``capture``, ``frames_per_job``) and one block per stage
(``cage``, ``tets``, ``rig``, ``fit``, ``track``, ...). ``config/config.yaml`` and the
README's settings table derive from it (the tests check that they agree); a rule hands
its stage its block (``--settings JSON``), and the library's options take the defaults
and bounds of the settings they hold from it (:func:`block_defaults`, :func:`check`).
"""

from __future__ import annotations

import argparse
import copy
import functools
import json
import numbers

import jsonschema
import numpy as np
import yaml

from cagetrack.errors import InputError
from cagetrack.io.schemas import SCHEMA_DIR
from cagetrack.io.yamlio import load_yaml

SCHEMA_FILE = "config.schema.yaml"
# Where a user finds the keys: named by the errors.
CONFIG_FILE = "config/config.yaml"
# The flat keys of earlier versions and where each went: a run given one stops with a
# line naming the new key.
MOVED = {
    "cage_vertices": "cage.vertices",
    "cage_clearance": "cage.clearance",
    "cage_from_motion": "cage.from_motion",
    "cage_reference": "cage.reference",
    "tet_edge_length": "tets.edge_length",
    "tet_refinements": "tets.refinements",
    "tet_stop_energy": "tets.stop_energy",
    "coordinates": "rig.coordinates",
    "solver": "rig.solver",
    "constraint_fraction": "fit.constraint_fraction",
    "constraint_strategy": "fit.constraint_strategy",
    "constraints_file": "fit.constraints_file",
    "seed": "fit.seed",
    "laplacian_weight": "fit.laplacian_weight",
    "weight_calibration_frames": "fit.calibration_frames",
    "fit_rotations": "fit.rotations",
    "fit_loss": "fit.loss",
    "fit_huber_threshold": "fit.huber_threshold",
    "fit_iterations": "fit.iterations",
    "fit_temporal_weight": "fit.temporal_weight",
    "track_samples": "track.samples",
    "track_temporal_shape": "track.temporal_shape",
    "track_reconstruction": "track.reconstruction",
    "track_loss_factor": "track.loss_factor",
    "track_silhouette_weight": "track.silhouette_weight",
    "track_edge_prior": "track.edge_prior",
    "track_motion_gate": "track.motion_gate",
    "track_velocity": "track.velocity",
    "overlay_frames": "score.overlay_frames",
    "overlay_cameras": "score.overlay_cameras",
    "report_worst_views": "report.worst_views",
    "player_images": "player.images",
    "player_weights": "player.weights",
    "sequence_format": "export.sequence_format",
    "rig_weights": "export.rig_weights",
    "rebind_meshes": "rebind.meshes",
}


@functools.cache
def schema() -> dict:
    """The config schema as a dict (JSON Schema, draft 2020-12)."""
    with open(SCHEMA_DIR / SCHEMA_FILE, encoding="utf-8") as fh:
        return load_yaml(fh)


def _is_block(spec: dict) -> bool:
    return "properties" in spec


def _block_spec(name: str) -> dict:
    """The schema of block ``name``; KeyError names an unknown block."""
    spec = schema()["properties"][name]
    if not _is_block(spec):
        raise KeyError(f"{name} is a setting, not a block of settings")
    return spec


def _defaults_of(spec: dict):
    if _is_block(spec):
        return {key: _defaults_of(sub) for key, sub in spec["properties"].items()}
    return copy.deepcopy(spec["default"])


def defaults() -> dict:
    """Every setting's default, nested as ``config/config.yaml`` holds them."""
    return _defaults_of(schema())


def block_defaults(name: str) -> dict:
    """``{key: default}`` of block ``name`` (``"track"``), in the schema's order."""
    return _defaults_of(_block_spec(name))


def check(name: str, values: dict) -> None:
    """Check some of block ``name``'s settings against the schema.

    Parameters
    ----------
    name : str
        The block, e.g. ``"track"``.
    values : dict
        ``{key: value}`` of any of the block's keys; numpy scalars count as numbers.

    Raises
    ------
    InputError
        ``setting <block>.<key>: got <value>; allowed: <what the schema allows>`` for the
        first bad key in the schema's order, or ``unknown setting`` for a key the block
        does not have (a ``ValueError``).
    """
    _check(values, _block_spec(name), (name,))


def block(name: str, values: dict | None = None) -> dict:
    """Block ``name``'s settings: ``values`` checked (:func:`check`) over the defaults."""
    values = {} if values is None else values
    check(name, values)
    return {**block_defaults(name), **values}


def check_config(config: dict) -> None:
    """Validate a workflow config against the schema, with a one-line error.

    Snakemake reads ``--config key=false`` and every value inside ``--config
    block='{key: value}'`` as text: such text is read as YAML would, in place, where the
    schema wants something else. Keys a block leaves out are not filled in (Snakemake's
    ``validate`` does that from the schema's defaults).

    Raises
    ------
    InputError
        ``setting <key>: moved to <block>.<key> (see config/config.yaml)`` for a flat key
        of earlier versions; ``setting <block>.<key>: <problem>`` for an unknown key or the
        first bad value in the schema's order (``got ...; allowed: ...``).
    """
    moved = next((key for key in config if key in MOVED), None)
    if moved is not None:
        raise InputError(f"setting {moved}", f"moved to {MOVED[moved]} (see {CONFIG_FILE})")
    _read_text(config, schema())
    _check(config, schema(), ())


def _check(values: dict, spec: dict, where: tuple) -> None:
    props = spec["properties"]
    unknown = next((key for key in values if key not in props), None)
    if unknown is not None:
        raise _error(where + (unknown,), "unknown setting (the settings are the keys of "
                                         f"{CONFIG_FILE})")
    for key, sub in props.items():
        if key not in values:
            continue
        value = values[key]
        if _is_block(sub) and isinstance(value, dict):
            _check(value, sub, where + (key,))
        elif _is_block(sub) or not _validator(sub).is_valid(value):
            raise _error(where + (key,), f"got {_shown(value)}; allowed: {_allowed(sub)}")


def _error(where: tuple, problem: str) -> InputError:
    return InputError(f"setting {'.'.join(where)}", problem)


def _read_text(values: dict, spec: dict) -> None:
    """Text values read as YAML, in place, where the schema does not take the text."""
    props = spec["properties"]
    for key, value in values.items():
        sub = props.get(key)
        if sub is not None and _is_block(sub) and isinstance(value, dict):
            _read_text(value, sub)
        elif sub is not None and not _is_block(sub) and isinstance(value, str):
            values[key] = _as_yaml(value, sub)


def _as_yaml(text: str, spec: dict):
    """``text`` as YAML reads it (``"2"``, ``"false"``, ``"null"``), unless the schema
    takes the text itself and it is not YAML's null where the schema takes null."""
    try:
        read = load_yaml(text)
    except yaml.YAMLError:
        return text
    valid = _validator(spec).is_valid
    return text if valid(text) and not (read is None and valid(None)) else read


def _is_number(checker, value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_integer(checker, value) -> bool:
    return _is_number(checker, value) and float(value).is_integer()


def _is_boolean(checker, value) -> bool:
    return isinstance(value, (bool, np.bool_))


# JSON Schema's types, with numpy's scalars for the library's options.
_Validator = jsonschema.validators.extend(
    jsonschema.Draft202012Validator,
    type_checker=jsonschema.Draft202012Validator.TYPE_CHECKER.redefine_many(
        {"number": _is_number, "integer": _is_integer, "boolean": _is_boolean}))


def _validator(spec: dict):
    return _Validator(spec)


def _shown(value) -> str:
    """A value as the user wrote it: ``0.5``, ``'heavy'`` (numpy scalars as Python's)."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def _allowed(spec: dict) -> str:
    """What a setting's schema allows, in words: ``one of harmonic, mean_value``."""
    if _is_block(spec):
        return f"a block of settings (see {CONFIG_FILE})"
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


def _json_object(text: str) -> dict:
    """An argparse type: a JSON object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"not a JSON object: {text}")
    return value


def add_option(parser: argparse.ArgumentParser, name: str) -> None:
    """A stage's ``--settings JSON``: its block ``name`` as the workflow hands it (read
    with :func:`block`, which fills the keys left out with their defaults)."""
    parser.add_argument("--settings", type=_json_object, default={}, metavar="JSON",
                        help=f"the {name} block of {CONFIG_FILE} as a JSON object; keys "
                             "left out take their defaults (default: all)")


def _cell(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    return f"`{value}`" if isinstance(value, str) else str(value)


def _rows(spec: dict, where: tuple) -> list[str]:
    rows = []
    for key, sub in spec["properties"].items():
        name = ".".join(where + (key,))
        meaning = " ".join(sub["description"].split()).replace("|", "\\|")
        if _is_block(sub):
            rows += [f"| **`{name}`** | | {meaning} |", *_rows(sub, where + (key,))]
        else:
            rows.append(f"| `{name}` | {_cell(sub['default'])} | {meaning} |")
    return rows


def markdown_table() -> str:
    """The README's settings table: key (``block.key``), default and meaning of every
    setting, each block's keys under its own row."""
    rows = ["| key | default | meaning |", "|---|---|---|", *_rows(schema(), ())]
    return "\n".join(rows) + "\n"


if __name__ == "__main__":   # python -m cagetrack.settings: the README's table
    print(markdown_table(), end="")
