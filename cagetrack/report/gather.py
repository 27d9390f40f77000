"""What the report gathers from a run's files: the score tables, the tracker's choices,
the worst views' pictures, the accuracy curve and the stages' timings."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cagetrack.capture.folder import load_capture
from cagetrack.coords.deform import deform
from cagetrack.fit.curve import read_accuracy_curve
from cagetrack.io.h5store import get_json, open_checked
from cagetrack.io.tables import read_table
from cagetrack.report.summary import benchmark_stats, overall_error, worst_views
from cagetrack.score.overlays import find_overlays
from cagetrack.score.scoring import draw_view


def read_scores(folders: list[str | os.PathLike], camera_names: list[str],
                misfits: dict[int, float] | None = None) -> tuple[list, list, dict]:
    """The score stage's tables and overlay pictures of every chunk.

    Parameters
    ----------
    folders : list of path
        The chunks' score folders (``frames.csv``, ``cameras.csv``, ``overlays/``).
    camera_names : list of str
        The capture's cameras, in order.
    misfits : dict, optional
        Track mode: ``{frame: misfit}`` of :func:`tracking_parameters`, each frame row's
        ``tracking_misfit`` (None for a frame without one).

    Returns
    -------
    frame_rows : list of dict
        ``frame_metrics`` rows by frame.
    camera_rows : list of dict
        ``camera_metrics`` rows by frame, then camera in capture order.
    grid : dict
        :func:`cagetrack.score.find_overlays` of the chunks' overlay folders.
    """
    folders = [Path(d) for d in folders]
    order = {name: i for i, name in enumerate(camera_names)}
    frame_rows = sorted((r for d in folders for r in read_table(d / "frames.csv",
                                                                "frame_metrics")),
                        key=lambda r: r["frame"])
    if misfits is not None:
        for row in frame_rows:
            row["tracking_misfit"] = misfits.get(row["frame"])
    camera_rows = sorted((r for d in folders for r in read_table(d / "cameras.csv",
                                                                 "camera_metrics")),
                         key=lambda r: (r["frame"], order[r["camera"]]))
    return frame_rows, camera_rows, find_overlays([d / "overlays" for d in folders])


def tracking_parameters(paths: list[str | os.PathLike]) -> tuple[dict, dict]:
    """The tracker's options, what it decided the reconstructions are, the frames it lost
    (and found again or not), over the chunks' cages files; and ``{frame: misfit}``."""
    chunks = []
    for path in paths:
        with open_checked(path, "cages") as f:
            chunks.append((f["frames"][:].tolist(), get_json(f, "parameters")))
    per_frame = [(frame, params["lost"][i], params["reliable"][i],
                  params.get("fit", [None] * len(frames))[i])
                 for frames, params in chunks for i, frame in enumerate(frames)]
    first = chunks[0][1]
    fit = {"mode": "track", **first["options"],
           "reconstruction": first.get("reconstruction"),
           "lost_frames": [f for f, lost, _, _ in per_frame if lost],
           "recovered_frames": [f for f, lost, ok, _ in per_frame if lost and ok],
           "unrecovered_frames": [f for f, lost, ok, _ in per_frame if lost and not ok]}
    return fit, {f: misfit for f, _, _, misfit in per_frame}


def worst_view_pictures(capture_root: str | os.PathLike, animation: dict,
                        camera_rows: list[dict], count: int) -> list[tuple[dict, dict]]:
    """The ``count`` worst views (:func:`worst_views`) with their pictures
    (:func:`cagetrack.score.draw_view`).

    They are drawn from the exported cage animation alone (``H @ cage``), so that the
    pictures show what an animator gets, not the regenerate stage's files.

    Parameters
    ----------
    capture_root : path
        The capture folder (its cameras and images).
    animation : dict
        :func:`cagetrack.export.read_animation` of export/cage_animation.h5.
    camera_rows : list of dict
        ``camera_metrics`` rows.
    count : int
        How many views.
    """
    capture = load_capture(capture_root)
    cameras = {c.name: c for c in capture.load_cameras()}
    index = {int(f): k for k, f in enumerate(animation["frames"])}
    h = animation["H"].astype(np.float64)
    worst = []
    for view in worst_views(camera_rows, count=count):
        k = index[view["frame"]]
        pictures = draw_view(capture, cameras[view["camera"]], view["frame"],
                             deform(h, animation["cages"][k]), animation["template/faces"],
                             cage=(animation["cages"][k].astype(float),
                                   animation["cage/faces"]))
        worst.append((view, pictures))
    return worst


def accuracy_figures(path: str | os.PathLike, fit: dict, frame_rows: list[dict],
                     diagonal: float) -> tuple[dict, dict]:
    """The accuracy curve file (:mod:`cagetrack.fit.curve`) and the run's own fit over
    every frame as a row of it, for :func:`cagetrack.report.render_figures`.

    Parameters
    ----------
    path : path
        fit/accuracy_curve.json.
    fit : dict
        The fit solver's parameters (``constraints``, ``constraint_fraction``,
        ``laplacian_weight``, ``weight_choice``).
    frame_rows : list of dict
        ``frame_metrics`` rows.
    diagonal : float
        The template's bounding-box diagonal, scene units.
    """
    rms, largest = overall_error(frame_rows)
    run = {k: fit[k] for k in ("constraints", "constraint_fraction", "laplacian_weight",
                               "weight_choice")}
    return (read_accuracy_curve(path),
            {**run, "rms_error_pct_diag": 100 * rms / diagonal,
             "max_error_pct_diag": 100 * largest / diagonal})


def stage_timings(benchmarks: dict[str, list[str | os.PathLike]]) -> dict:
    """:func:`benchmark_stats` of each stage's Snakemake benchmark files,
    ``{stage: paths}``, in that order."""
    return {stage: benchmark_stats(paths) for stage, paths in benchmarks.items()}
