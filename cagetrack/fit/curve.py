"""The paper's Fig. 5: the fit's vertex error against the share of constrained vertices,
and its file (``schemas/accuracy_curve.schema.yaml``).

At every share the constraints and the Laplacian weight are chosen as plan_fit chooses
them (:func:`cagetrack.fit.plan.plan_fit`), so the curve passes through the run's own
fit at the run's share, and the frames are fitted and measured against their meshes.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence

import jsonschema
import numpy as np

from cagetrack.coords.deform import frames_product
from cagetrack.errors import InputError
from cagetrack.fit.constraints import constraint_count
from cagetrack.fit.plan import least_constraints, plan_fit
from cagetrack.fit.solver import FitOptions
from cagetrack.fit.temporal import smooth_in_time
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.io.h5store import SCHEMA_DIR
from cagetrack.io.jsonio import read_json, write_json
from cagetrack.io.yamlio import load_yaml

FORMAT = "accuracy_curve"
FORMAT_VERSION = 1
SCHEMA_FILE = "accuracy_curve.schema.yaml"
# The shares of the paper's Fig. 5, from 1 % to every vertex.
FRACTIONS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def accuracy_curve(rig, frames: np.ndarray, *, fractions: Sequence[float] = FRACTIONS,
                   strategy: str, seed: int, weight, options: FitOptions = FitOptions(),
                   calibration: np.ndarray | None = None,
                   positions: np.ndarray | None = None, minimum: int | None = None,
                   diagonal: float | None = None) -> list[dict]:
    """The vertex error of the fit of ``frames`` at every share of constrained vertices.

    Parameters
    ----------
    rig : cagetrack.rig.Rig
    frames : (F, m, 3) float array, scene units
        The meshes fitted and measured against: every frame of a sequence, or evenly
        spaced ones to bound the cost.
    fractions : sequence of float, keyword-only
        Shares of the template's vertices to constrain, each in (0, 1]; a share below
        ``minimum`` constraints gets ``minimum``.
    strategy, seed, weight, options, calibration, minimum : keyword-only
        How the constraints and the weight are chosen, as for
        :func:`cagetrack.fit.plan.plan_fit` (``strategy`` random, even or adaptive).
    positions : (F,) int array, keyword-only, optional
        The frames' positions in their sequence, increasing (default: consecutive), for
        the temporal smoothing of ``options.temporal_weight``, which joins consecutive
        frames only.
    diagonal : float, keyword-only, optional
        The length the errors are percentages of, scene units (default: the rig's
        template's bounding-box diagonal).

    Returns
    -------
    list of dict, one per share in the order given
        ``fraction`` (as asked), ``constraints`` (s), ``constraint_fraction`` (s / m),
        ``laplacian_weight`` (scale-free, the one used), ``weight_choice`` (fixed,
        heldout or loo), ``rms_error`` (over every vertex and frame) and ``max_error``
        (scene units) and both as % of ``diagonal`` (``rms_error_pct_diag``,
        ``max_error_pct_diag``).
    """
    v = np.asarray(frames, dtype=np.float64)
    h = np.asarray(rig.weights, dtype=np.float64)
    m = h.shape[0]
    if v.ndim != 3 or v.shape[0] == 0 or v.shape[1:] != (m, 3):
        raise ValueError(f"frames must be (F, {m}, 3) with F >= 1, got {v.shape}")
    at = np.arange(v.shape[0]) if positions is None else np.asarray(positions, dtype=np.int64)
    diagonal = bbox_diagonal(rig.template_vertices) if diagonal is None else float(diagonal)
    if not diagonal > 0:
        raise ValueError(f"diagonal must be > 0, got {diagonal}")
    minimum = least_constraints(rig) if minimum is None else minimum
    rows, by_count = [], {}
    for fraction in fractions:
        # Shares that round to one count (those below the minimum) get one plan.
        count = constraint_count(m, fraction, minimum)
        if count in by_count:
            rows.append({**by_count[count], "fraction": float(fraction)})
            continue
        fitter, s, params = plan_fit(rig, fraction=fraction, strategy=strategy, seed=seed,
                                     weight=weight, options=options, calibration=calibration,
                                     minimum=minimum)
        cages = smooth_in_time(fitter.fit(v[:, s]), at, weight=options.temporal_weight)
        dist = np.linalg.norm(frames_product(h, cages) - v, axis=2)
        rms, largest = float(np.sqrt(np.mean(np.square(dist)))), float(dist.max())
        rows.append({"fraction": float(fraction), "constraints": int(s.size),
                     "constraint_fraction": params["constraint_fraction"],
                     "laplacian_weight": float(params["laplacian_weight"]),
                     "weight_choice": params["weight_choice"],
                     "rms_error": rms, "max_error": largest,
                     "rms_error_pct_diag": 100.0 * rms / diagonal,
                     "max_error_pct_diag": 100.0 * largest / diagonal})
        by_count[count] = rows[-1]
    return rows


@functools.cache
def _schema() -> dict:
    with open(SCHEMA_DIR / SCHEMA_FILE, encoding="utf-8") as fh:
        return load_yaml(fh)


def write_accuracy_curve(path: str | os.PathLike, curve: dict) -> None:
    """Write an accuracy curve file atomically: ``curve`` (the schema's keys but
    ``format`` and ``format_version``, which are added) checked against its schema
    (``jsonschema.ValidationError`` if it does not follow it)."""
    document = {"format": FORMAT, "format_version": FORMAT_VERSION, **curve}
    jsonschema.validate(document, _schema())
    write_json(path, document)


def read_accuracy_curve(path: str | os.PathLike) -> dict:
    """Read an accuracy curve file (:func:`write_accuracy_curve`), checked.

    Raises
    ------
    InputError
        Naming the file: unreadable, not JSON, another format or version, or not
        following ``schemas/accuracy_curve.schema.yaml``.
    """
    document = read_json(path)
    found = (document.get("format"), document.get("format_version")) \
        if isinstance(document, dict) else (None, None)
    if found != (FORMAT, FORMAT_VERSION):
        raise InputError(path, f"is format {found[0]!r} version {found[1]!r}, expected "
                               f"{FORMAT!r} version {FORMAT_VERSION}")
    try:
        jsonschema.validate(document, _schema())
    except jsonschema.ValidationError as exc:
        where = "/".join(str(p) for p in exc.absolute_path) or "the document"
        raise InputError(path, f"{where}: {exc.message} (schemas/{SCHEMA_FILE})") from None
    return document
