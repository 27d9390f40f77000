"""Aggregate a run's scores, sizes and stage timings into summary.json
(``schemas/summary.schema.yaml``)."""

from __future__ import annotations

import csv
import math
import os

import jsonschema
import numpy as np

from cagetrack import settings
from cagetrack.io.h5store import SCHEMA_DIR
from cagetrack.io.yamlio import load_yaml

FORMAT_VERSION = 3
STAGES = ("check_capture", "prepare_cage", "rig", "fit", "regenerate", "score", "export",
          "report")


def benchmark_stats(paths: list[str | os.PathLike]) -> dict:
    """Wall time and memory of a stage's jobs, from their Snakemake benchmark files.

    Parameters
    ----------
    paths : list of path
        One ``.tsv`` per job (columns ``s`` and ``max_rss`` among others; a job run with
        ``--benchmark-repeats`` has several rows, which all count).

    Returns
    -------
    dict
        ``jobs`` (int), ``seconds`` (sum of wall-clock seconds, float), ``longest_seconds``
        (the slowest job) and ``max_rss_mb`` (the largest resident memory, MB; None when
        Snakemake did not measure it, as for very short jobs).
    """
    seconds, rss = [], []
    for path in paths:
        with open(path, newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh, delimiter="\t"):
                seconds.append(float(row["s"]))
                rss.append(_number(row.get("max_rss")))
    measured = [r for r in rss if r is not None]
    return {"jobs": len(paths), "seconds": float(sum(seconds)),
            "longest_seconds": float(max(seconds, default=0.0)),
            "max_rss_mb": max(measured) if measured else None}


def worst_views(camera_rows: list[dict], *, count: int) -> list[dict]:
    """The views with the largest silhouette overlap error, at most one per frame.

    Parameters
    ----------
    camera_rows : list of dict
        ``camera_metrics`` rows.
    count : int
        How many views, >= 0.

    Returns
    -------
    list of dict
        ``frame``, ``camera``, ``silhouette_overlap_error``, worst first; ties keep the
        rows' order.
    """
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    order = sorted(range(len(camera_rows)),
                   key=lambda i: -camera_rows[i]["silhouette_overlap_error"])
    picked, frames = [], set()
    for i in order:
        row = camera_rows[i]
        if len(picked) == count:
            break
        if row["frame"] not in frames:
            frames.add(row["frame"])
            picked.append({k: row[k] for k in ("frame", "camera", "silhouette_overlap_error")})
    return picked


def summarize(*, capture: dict, cage: dict, rig_parameters: dict, rig_checks: dict,
              cage_vertices: int, fit: dict, frame_rows: list[dict], camera_rows: list[dict],
              timings: dict, storage: dict, rig_files: dict | None = None,
              worst_count: int = settings.block_defaults("report")["worst_views"]) -> dict:
    """The summary of a run.

    Parameters
    ----------
    capture : dict
        capture.json of the check stage.
    cage : dict
        The prepare-cage report (cage.json).
    rig_parameters, rig_checks : dict
        How the rig was built and the measured properties of H.
    cage_vertices : int
        n.
    fit : dict
        How the cages were made: the fit solver's parameters (fit mode), or the tracker's
        (track mode, ``{"mode": "track", ...}``).
    frame_rows, camera_rows : list of dict
        ``frame_metrics`` and ``camera_metrics`` rows (``schemas/metrics.schema.yaml``).
    timings : dict
        :func:`benchmark_stats` of each stage (``report`` with one job: its own time).
    storage : dict of int
        Bytes: ``animation`` (the cage animation file), ``cages`` (its per-frame part,
        :func:`cagetrack.export.animation.storage_bytes`) and ``usd`` (the USD export).
    rig_files : dict, optional
        Per rig file (``cage_rig.usda``, ``cage_rig.glb``): ``bytes``, ``weights``,
        ``rms_error`` and ``max_error`` against the cage animation
        (:func:`cagetrack.export.bundle.rig_file_errors`).
    worst_count : int
        Number of :func:`worst_views` to list.

    Returns
    -------
    dict following ``schemas/summary.schema.yaml``.
    """
    if not frame_rows or not camera_rows:
        raise ValueError(f"need scores of at least one frame and camera, got "
                         f"{len(frame_rows)} frame and {len(camera_rows)} camera rows")
    column = {key: np.array([r[key] for r in frame_rows]) for key in frame_rows[0]}
    cameras = list(dict.fromkeys(r["camera"] for r in camera_rows))
    tracked = fit.get("mode") == "track"
    return {
        "format_version": FORMAT_VERSION,
        "capture": capture["name"],
        "mode": "track" if tracked else "fit",
        "units": capture["units"],
        "fps": capture["fps"],
        "frames": len(frame_rows),
        "first_frame": int(column["frame"].min()),
        "last_frame": int(column["frame"].max()),
        "cameras": len(cameras),
        "camera_names": cameras,
        "model_vertices": capture["model_vertices"],
        "model_faces": capture["model_faces"],
        "cage_vertices": int(cage_vertices),
        "cage": {k: cage[k] for k in ("source", "genus", "reference_frame") if k in cage},
        "coordinates": rig_parameters.get("coordinates", "harmonic"),
        **(_tracking(fit, column) if tracked else _fitting(fit)),
        **_errors(frame_rows, column, capture["template_diagonal"]),
        **_deformation(column),
        **_silhouettes(camera_rows, cameras, worst_count),
        **_sizes(capture, len(frame_rows), storage, rig_files),
        "rig_checks": rig_checks,
        "seconds": {stage: t["seconds"] for stage, t in timings.items()},
        "jobs": {stage: {k: t[k] for k in ("jobs", "longest_seconds", "max_rss_mb")}
                 for stage, t in timings.items()},
    }


def _fitting(fit: dict) -> dict:
    """A fit run's solver parameters, from the fit stage's ``fit`` parameters."""
    return {"constraint_fraction": fit["constraint_fraction"],
            "laplacian_weight": fit["laplacian_weight"],
            "laplacian_weight_effective": fit.get("weight_effective"),
            "weight_choice": fit.get("weight_choice", "fixed"),
            "constraint_strategy": fit.get("strategy", "random"),
            "fit_options": fit.get("options", {}),
            "seed": fit["seed"]}


def _errors(frame_rows: list[dict], column: dict, diagonal: float) -> dict:
    """The vertex error against ground truth (:func:`overall_error`; None without), scene
    units and % of the template's bounding-box ``diagonal``."""
    error = overall_error(frame_rows)
    measured = error is not None
    rms_all = error[0] if measured else None
    return {"rms_error": rms_all,
            "max_error": error[1] if measured else None,
            "rms_error_pct_diag": 100.0 * rms_all / diagonal if measured else None,
            "error_by_tenth_pct_diag": (_by_tenth(column["rms_error"].astype(float), diagonal)
                                        if measured else None)}


def _deformation(column: dict) -> dict:
    """The cages' edge length variation (mean and largest over the frames) and volume
    variation (RMS and largest in magnitude), from the frames' metrics ``column``."""
    return {"edge_length_variation": float(column["edge_length_variation"].mean()),
            "edge_length_variation_max": float(column["edge_length_variation"].max()),
            "volume_variation": float(np.sqrt(np.mean(column["volume_variation"] ** 2))),
            "volume_variation_max": float(np.abs(column["volume_variation"]).max())}


def _silhouettes(camera_rows: list[dict], cameras: list[str], worst_count: int) -> dict:
    """The silhouette overlap error: mean and largest over the views, mean per camera,
    and the ``worst_count`` :func:`worst_views`."""
    views = np.array([r["silhouette_overlap_error"] for r in camera_rows])
    return {"silhouette_overlap_error": float(views.mean()),
            "silhouette_overlap_error_max": float(views.max()),
            "silhouette_overlap_error_per_camera": {
                name: float(np.mean([r["silhouette_overlap_error"] for r in camera_rows
                                     if r["camera"] == name])) for name in cameras},
            "worst_views": worst_views(camera_rows, count=worst_count)}


def _sizes(capture: dict, frames: int, storage: dict, rig_files: dict | None) -> dict:
    """The bytes of the mesh sequence, the cage animation and its parts, the USD export
    and the rig files (with their errors also in % of the template's diagonal)."""
    diagonal = capture["template_diagonal"]
    return {
        "bytes_mesh_sequence": capture["bytes_mesh_sequence"],
        "bytes_cage_sequence": int(storage["animation"]),
        "bytes_cages": int(storage["cages"]),
        "bytes_rig": int(storage["animation"] - storage["cages"]),
        "bytes_mesh_positions_float32": 12 * frames * capture["model_vertices"],
        "bytes_usd": int(storage["usd"]),
        **({"rig_files": {name: {**f, **{f"{key}_pct_diag": 100.0 * f[key] / diagonal
                                         for key in ("rms_error", "max_error")}}
                          for name, f in rig_files.items()}} if rig_files else {}),
    }


def overall_error(frame_rows: list[dict]) -> tuple[float, float] | None:
    """The vertex error over every frame, scene units: (RMS over every vertex of every
    frame, from the frames' RMS errors; the largest), or None when a frame has none (a
    track capture without ground truth). ``frame_rows``: ``frame_metrics`` rows."""
    if any(r["rms_error"] is None for r in frame_rows):
        return None
    rms = np.array([r["rms_error"] for r in frame_rows], dtype=np.float64)
    return (float(np.sqrt(np.mean(rms ** 2))),
            float(max(r["max_error"] for r in frame_rows)))


def _by_tenth(rms: np.ndarray, diagonal: float) -> dict:
    """The RMS vertex error, % of the diagonal, of the sequence's first and last tenth."""
    pct = 100.0 * rms / diagonal
    tenth = max(1, len(pct) // 10)
    return {"first_tenth": float(np.sqrt(np.mean(pct[:tenth] ** 2))),
            "last_tenth": float(np.sqrt(np.mean(pct[-tenth:] ** 2)))}


_TRACKING = ("reconstruction", "lost_frames", "recovered_frames", "unrecovered_frames")


def _tracking(fit: dict, column: dict) -> dict:
    """A track run's ``track_options`` (the tracker's parameters) and ``tracking`` (its
    decisions and its own measure of fit, from the per-frame ``tracking_misfit``)."""
    misfit = [m for m in column.get("tracking_misfit", []) if m is not None]
    return {"track_options": {k: v for k, v in fit.items()
                              if k != "mode" and k not in _TRACKING},
            "tracking": {**{k: fit.get(k, []) for k in _TRACKING[1:]},
                         "reconstruction": fit.get("reconstruction"),
                         "misfit_mean": float(np.mean(misfit)) if misfit else None,
                         "misfit_max": float(np.max(misfit)) if misfit else None}}


def validate_summary(summary: dict) -> None:
    """Raise jsonschema.ValidationError unless ``summary`` follows its schema."""
    with open(SCHEMA_DIR / "summary.schema.yaml", encoding="utf-8") as fh:
        jsonschema.validate(summary, load_yaml(fh))


def _number(text) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None
