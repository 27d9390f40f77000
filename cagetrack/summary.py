"""Aggregate per-frame scores and stage timings into the capture's summary.json."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import jsonschema
import numpy as np
import yaml

from cagetrack.h5store import SCHEMA_DIR

FORMAT_VERSION = 1
STAGES = ("prepare_cage", "rig", "fit", "regenerate", "score", "report")


def read_csv(paths: list[str | os.PathLike]) -> list[dict]:
    """Rows of several CSV files with the same header, numbers converted to float."""
    rows = []
    for path in paths:
        with open(path, newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                rows.append({k: (v if k == "camera" else float(v)) for k, v in row.items()})
    return rows


def benchmark_seconds(paths: list[str | os.PathLike]) -> float:
    """Total wall-clock seconds (column ``s``) of Snakemake benchmark files."""
    total = 0.0
    for path in paths:
        with open(path, newline="", encoding="utf-8") as fh:
            total += sum(float(row["s"]) for row in csv.DictReader(fh, delimiter="\t"))
    return total


def summarize(*, capture: dict, cage: dict, rig_checks: dict, fit: dict, frame_rows: list[dict],
              camera_rows: list[dict], seconds: dict, bytes_animation: int,
              cage_vertices: int) -> dict:
    """The summary of a run (``schemas/summary.schema.yaml``).

    Parameters
    ----------
    capture : dict
        capture.json of the check stage.
    cage : dict
        The prepare-cage report.
    rig_checks : dict
        The rig's checks.
    fit : dict
        The solver's parameters.
    frame_rows, camera_rows : list of dict
        Per-frame and per-(frame, camera) scores.
    seconds : dict
        Wall-clock seconds per stage.
    bytes_animation : int
        Size of the exported cage animation file.
    cage_vertices : int
    """
    rms = np.array([r["rms_error"] for r in frame_rows])
    vol = np.array([r["volume_variation"] for r in frame_rows])
    rms_all = float(np.sqrt(np.mean(rms ** 2)))
    return {
        "format_version": FORMAT_VERSION,
        "capture": capture["name"],
        "units": capture["units"],
        "frames": len(frame_rows),
        "cameras": len(capture["cameras"]),
        "model_vertices": capture["model_vertices"],
        "cage_vertices": cage_vertices,
        "constraint_fraction": fit["constraint_fraction"],
        "laplacian_weight": fit["laplacian_weight"],
        "seed": fit["seed"],
        "rms_error": rms_all,
        "max_error": float(max(r["max_error"] for r in frame_rows)),
        "rms_error_pct_diag": 100.0 * rms_all / capture["template_diagonal"],
        "edge_length_variation": float(np.mean([r["edge_length_variation"] for r in frame_rows])),
        "volume_variation": float(np.sqrt(np.mean(vol ** 2))),
        "silhouette_overlap_error": float(np.mean([r["silhouette_overlap_error"]
                                                   for r in camera_rows])),
        "bytes_mesh_sequence": capture["bytes_mesh_sequence"],
        "bytes_cage_sequence": int(bytes_animation),
        "cage": {k: cage[k] for k in ("source", "genus") if k in cage},
        "rig_checks": rig_checks,
        "seconds": {stage: float(seconds.get(stage, 0.0)) for stage in seconds},
    }


def validate_summary(summary: dict) -> None:
    """Raise jsonschema.ValidationError unless ``summary`` follows its schema."""
    with open(SCHEMA_DIR / "summary.schema.yaml", encoding="utf-8") as fh:
        jsonschema.validate(summary, yaml.safe_load(fh))


def schema_path() -> Path:
    return SCHEMA_DIR / "summary.schema.yaml"
