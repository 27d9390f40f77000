"""The report page: one self-contained HTML file (plots and pictures inlined).

Sections: the capture and settings, the summary, per-frame curves of every metric (the
paper's Fig. 6) and the silhouette error of every view, the accuracy against the share of
constrained vertices (Fig. 5) when the run measured it, the worst views with the
paper's Fig. 4 pictures (cage, wireframe, overlap), the wireframe and overlap pictures
of evenly spaced frames in every camera (Fig. 7), the storage comparison and the stage
timings. Pictures are inlined as JPEG thumbnails, plots as PNG, so the page needs no
other file and opens anywhere.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2

from cagetrack.errors import InputError
from cagetrack.report.datauri import data_uri, jpeg_data_uri
from cagetrack.report.plots import accuracy_plot, metric_plots, view_heatmap
from cagetrack.report.templates import render

SECTIONS = (("settings", "Capture and settings"), ("summary", "Summary"),
            ("curves", "Per-frame metrics (Fig. 6)"),
            ("worst", "Worst views (Fig. 4)"), ("overlays", "Overlays (Fig. 7)"),
            ("storage", "Storage"), ("timings", "Timings"))
# After the per-frame metrics when the run measured it (setting report.accuracy_curve).
ACCURACY_SECTION = ("accuracy", "Accuracy against the share of constraints (Fig. 5)")


_GRID_HEIGHT = 240     # px of a Fig. 7 thumbnail
_WORST_HEIGHT = 560    # px of a worst-view picture
_JPEG_QUALITY = 90
_WORST_FRAMES = 5      # frames listed per metric in the worst-frames table
_CAPTIONS = {"cage": "cage over the regenerated mesh",
             "wireframe": "regenerated mesh on the image",
             "overlap": "silhouette overlap"}


def render_figures(frame_rows: list[dict], camera_rows: list[dict], *, units: str,
                   camera_names: list[str], worst: list[tuple[dict, dict]],
                   grid: dict[tuple[int, str], dict[str, Path]], max_grid_frames: int = 6,
                   accuracy: tuple[dict, dict] | None = None) -> dict:
    """The page's plots and pictures, encoded: the slow part of the report, done before
    the report's own time is taken for :func:`render_report`.

    Parameters
    ----------
    frame_rows, camera_rows : list of dict
        ``frame_metrics`` and ``camera_metrics`` rows.
    units : str, keyword-only
        Length unit of the capture.
    camera_names : list of str, keyword-only
        Cameras in capture order (the columns of the overlay grid).
    worst : list of (view, pictures), keyword-only
        The worst views (``summary["worst_views"]`` entries) with their pictures,
        ``{kind: (h, w, 3) uint8 RGB}`` (:func:`cagetrack.score.overlays.view_overlays`).
    grid : dict, keyword-only
        Overlay files of the chosen views: ``{(frame, camera): {kind: path}}``.
    max_grid_frames : int, keyword-only
        At most this many frames of ``grid`` are shown (evenly spaced), so a long list of
        overlay frames does not make a page of hundreds of megabytes.
    accuracy : (curve, run), keyword-only, optional
        An accuracy curve file's content (:mod:`cagetrack.fit.curve`) and the run's own
        fit over every frame as a curve row (``constraints``, ``constraint_fraction``,
        ``laplacian_weight``, ``weight_choice``, ``rms_error_pct_diag``,
        ``max_error_pct_diag``).

    Returns
    -------
    dict
        ``curves`` and ``heatmap`` (pictures: ``uri`` a data URI, ``size`` None), ``worst`` (per
        view its frame, camera, error text and pictures), ``overlays`` (the grid's
        cameras, rows of pictures and how many overlay frames there are) and ``accuracy``
        (None, or its plot, table rows and the frames it was measured on).

    Raises
    ------
    InputError
        If an overlay file cannot be read.
    """
    return {
        "curves": {"uri": data_uri(metric_plots(frame_rows, camera_rows, units), "image/png"),
                   "size": None},
        "heatmap": {"uri": data_uri(view_heatmap(camera_rows), "image/png"), "size": None},
        "worst": _worst_pictures(worst),
        "overlays": _grid_section(camera_names, grid, max_grid_frames),
        "accuracy": None if accuracy is None else _accuracy_section(*accuracy),
    }


def render_report(summary: dict, capture: dict, frame_rows: list[dict],
                  figures: dict, *, player: dict | None = None) -> str:
    """The HTML page of a run.

    Parameters
    ----------
    summary : dict
        summary.json's content.
    capture : dict
        capture.json of the check stage (for the capture's folder).
    frame_rows : list of dict
        ``frame_metrics`` rows.
    figures : dict
        :func:`render_figures` of the run.
    player : dict, keyword-only, optional
        The player page's statistics (``bytes``, ``k``, ``rms``, ``max``, ``diagonal``,
        :func:`cagetrack.report.player.write_player`): the summary links to
        ``player.html`` beside the report and states what its compression costs.

    Returns
    -------
    str
    """
    sections = list(SECTIONS)
    if figures["accuracy"] is not None:
        sections.insert([key for key, _ in SECTIONS].index("curves") + 1, ACCURACY_SECTION)
    return render(
        "report.html", name=summary["capture"], sections=sections, figures=figures,
        settings_rows=_settings_rows(summary, capture),
        summary_rows=_summary_rows(summary), player=_player_link(player),
        camera_rows=[(f"camera {c}", f"{100 * e:.2f}%") for c, e in
                     summary["silhouette_overlap_error_per_camera"].items()],
        worst_frames_rows=_worst_frames_rows(frame_rows),
        storage_rows=_storage_rows(summary), timing_rows=_timing_rows(summary))


def _fit_height(width: int, height: int, most: int) -> tuple[int, int]:
    """(width, height) scaled down to ``most`` px high (never up)."""
    if height <= most:
        return width, height
    return max(1, round(width * most / height)), most


def _thumbnail(rgb, height: int) -> dict:
    """A picture scaled down to ``height`` px: its JPEG data URI and size."""
    size = _fit_height(rgb.shape[1], rgb.shape[0], height)
    return {"uri": jpeg_data_uri(rgb, size, _JPEG_QUALITY), "size": size}


def _file_thumbnail(path: str | os.PathLike, height: int) -> dict:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(path, "cannot read overlay picture")
    return _thumbnail(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), height)


def _settings_rows(s: dict, capture: dict) -> list[tuple]:
    cage = s.get("cage", {})
    return [
        ("capture", f"{s['capture']} ({capture['root']})"),
        ("frames", f"{s['frames']} ({s['first_frame']}–{s['last_frame']}) at {s['fps']:g} fps"),
        ("cameras", f"{s['cameras']}: {', '.join(s['camera_names'])}"),
        ("units", s["units"]),
        ("template", f"{s['model_vertices']} vertices, {s['model_faces']} triangles"),
        ("cage", f"{s['cage_vertices']} vertices, {cage.get('source', '?')}, "
                 f"genus {cage.get('genus', '?')}"
                 + (f", built around frame {cage['reference_frame']}"
                    if cage.get("reference_frame") is not None else "")),
        ("coordinates", s["coordinates"]),
        ("mode", "track: every frame's cage estimated from the observations" if
         s["mode"] == "track" else "fit: every frame's cage fitted to its mesh"),
        *(_fit_rows(s) if s["mode"] == "fit" else _track_rows(s)),
    ]


def _track_rows(s: dict) -> list[tuple]:
    options, tracking = s.get("track_options", {}), s.get("tracking", {})
    lost, bad = tracking.get("lost_frames", []), tracking.get("unrecovered_frames", [])
    rows = [("tracker", ", ".join(f"{k} {v}" for k, v in options.items()
                                  if not isinstance(v, (dict, list))))]
    kind = tracking.get("reconstruction")
    if kind:
        how = ("set" if kind.get("source") == "setting" else
               f"decided from the first frames: {100 * kind['share_off_cones']:.1f}% of their "
               "points off the silhouettes' cones" if kind.get("share_off_cones") is not None
               else kind.get("source", ""))
        rows.append(("reconstructions", f"{kind['kind'].replace('_', ' ')} ({how})"))
    rows.append(("lost frames", f"{len(lost)} ({_frame_list(lost)}): {len(lost) - len(bad)} "
                                f"found again, {len(bad)} not ({_frame_list(bad)})"
                 if lost else "none"))
    if tracking.get("misfit_mean") is not None:
        rows.append(("tracker's own fit", f"silhouette misfit {100 * tracking['misfit_mean']:.2f}% "
                                          f"mean over frames, {100 * tracking['misfit_max']:.2f}% "
                                          "in the worst (measured without ground truth)"))
    return rows


def _frame_list(frames: list[int], most: int = 20) -> str:
    return ", ".join(map(str, frames[:most])) + (", …" if len(frames) > most else "")


def _fit_rows(s: dict) -> list[tuple]:
    return [("constraints", f"{100 * s['constraint_fraction']:.3g}% of the vertices, "
                            f"{s.get('constraint_strategy', 'random')}, seed {s['seed']}"),
            ("Laplacian weight", _weight_text(s)),
            ("fit", _fit_text(s.get("fit_options", {})))]


def _weight_text(s: dict) -> str:
    chosen = {"loo": " chosen by leave-one-out",
              "heldout": " chosen on the unconstrained vertices"}.get(s.get("weight_choice"), "")
    effective = s.get("laplacian_weight_effective")
    return (f"{s['laplacian_weight']:g}{chosen} (scale-free"
            + (f"; {effective:.4g} effective)" if effective is not None else ")"))


def _fit_text(options: dict) -> str:
    if not options:
        return "least squares"
    parts = ["rotation-aware" if options.get("rotations") else "fixed differential coordinates"]
    loss = options.get("loss", "l2")
    parts.append(f"huber loss at {options.get('huber_threshold', 4.0):g} sigma"
                 if loss == "huber" else "least squares")
    if options.get("rotations") or loss == "huber":
        passes = options.get("iterations", 1)
        parts.append(f"{passes} refinement pass{'es' if passes > 1 else ''}")
    if options.get("temporal_weight"):
        parts.append(f"temporal weight {options['temporal_weight']:g}")
    return ", ".join(parts)


def _summary_rows(s: dict) -> list[tuple]:
    return [
        ("silhouette overlap error", f"{100 * s['silhouette_overlap_error']:.2f}% mean over "
                                     f"views, {100 * s['silhouette_overlap_error_max']:.2f}% "
                                     "in the worst view"),
        ("edge-length variation", f"{100 * s['edge_length_variation']:.2f}% mean over frames, "
                                  f"{100 * s['edge_length_variation_max']:.2f}% in the worst"),
        ("volume variation", f"{100 * s['volume_variation']:.2f}% RMS over frames, "
                             f"{100 * s['volume_variation_max']:.2f}% in the worst"),
        *(_vertex_error_rows(s) if s["rms_error"] is not None else [
            ("vertex errors", "not measured: the capture has no meshes in correspondence "
                              "(ground_truth) to compare with")]),
        ("cage animation", f"{_mb(s['bytes_cage_sequence'])} for {s['frames']} frames, "
                           f"{s['bytes_mesh_sequence'] / max(s['bytes_cage_sequence'], 1):.1f}"
                           "× smaller than the input meshes"),
    ]


def _player_link(player: dict | None) -> dict | None:
    """What the summary says of the player page, as text."""
    if player is None:
        return None
    d = player["diagonal"]
    return {"size": _mb(player["bytes"]), "k": player["k"],
            "rms": f"{100 * player['rms'] / d:.3f}%", "max": f"{100 * player['max'] / d:.3f}%"}


def _vertex_error_rows(s: dict) -> list[tuple]:
    u, tenths = s["units"], s.get("error_by_tenth_pct_diag")
    rows = [("RMS vertex error", f"{s['rms_error']:.4g} {u} ({s['rms_error_pct_diag']:.3f}% "
                                 "of the template's diagonal)"),
            ("max vertex error", f"{s['max_error']:.4g} {u}")]
    if tenths:
        rows.append(("error by tenth", f"{tenths['first_tenth']:.3f}% of the diagonal in the "
                                       f"first tenth of the frames, {tenths['last_tenth']:.3f}% "
                                       "in the last (it follows the poses)"))
    return rows


def _worst_frames_rows(frame_rows: list[dict]) -> list[tuple]:
    metrics = (("silhouette overlap error", "silhouette_overlap_error", 100, "%"),
               ("edge-length variation", "edge_length_variation", 100, "%"),
               ("|volume variation|", "volume_variation", 100, "%"),
               ("RMS vertex error", "rms_error", 1, ""))
    rows = []
    for label, key, scale, unit in metrics:
        if any(r[key] is None for r in frame_rows):
            continue
        ranked = sorted(frame_rows, key=lambda r: -abs(r[key]))[:_WORST_FRAMES]
        rows.append((label, ", ".join(f"{int(r['frame'])} ({scale * r[key]:.3g}{unit})"
                                      for r in ranked)))
    return rows


def _worst_pictures(worst: list[tuple[dict, dict]]) -> list[dict]:
    """Per worst view: frame, camera, error text and its pictures (Fig. 4)."""
    views = []
    for view, pictures in worst:
        shown = []
        for kind in ("cage", "wireframe", "overlap"):
            if kind in pictures:
                shown.append({**_thumbnail(pictures[kind], _WORST_HEIGHT),
                              "alt": f"frame {view['frame']} camera {view['camera']} {kind}",
                              "caption": _CAPTIONS[kind]})
        views.append({"frame": view["frame"], "camera": view["camera"],
                      "error": f"{100 * view['silhouette_overlap_error']:.2f}%",
                      "pictures": shown})
    return views


def _grid_section(camera_names: list[str], grid: dict, max_frames: int) -> dict:
    """Fig. 7: per shown frame a row of wireframes and a row of overlaps (a picture or
    None per camera), and how many overlay frames there are."""
    frames = sorted({frame for frame, _ in grid})
    count = min(max_frames, len(frames))
    shown = [frames[round(i * (len(frames) - 1) / max(count - 1, 1))] for i in range(count)]
    cameras = [c for c in camera_names if any((f, c) in grid for f in frames)]
    rows = []
    for frame in shown:
        row = {"frame": frame}
        for kind in ("wireframe", "overlap"):
            paths = [grid.get((frame, camera), {}).get(kind) for camera in cameras]
            row[kind] = [None if path is None else _file_thumbnail(path, _GRID_HEIGHT)
                         for path in paths]
        rows.append(row)
    return {"frames": len(frames), "cameras": cameras, "rows": rows}


def _accuracy_section(curve: dict, run: dict) -> dict:
    """Fig. 5: the plot, a row per share of the curve (the row of the run's share marked)
    and the run's own fit, and the frames the curve was measured on."""
    def row(label, r, mark):
        weight = f"{r['laplacian_weight']:.3g} ({r['weight_choice']})"
        return (label, r["constraints"], f"{100 * r['constraint_fraction']:.2f}%", weight,
                f"{r['rms_error_pct_diag']:.3f}%", f"{r['max_error_pct_diag']:.3f}%", mark)

    rows = [row(f"{100 * r['fraction']:g}%", r,
                "this run's share" if r["constraints"] == run["constraints"] else "")
            for r in curve["rows"]]
    rows.append(row("this run, every frame", run, ""))
    return {"plot": {"uri": data_uri(accuracy_plot(curve, run), "image/png"), "size": None},
            "rows": rows, "frames": len(curve["frames"]),
            "sequence_frames": curve["sequence_frames"], "strategy": curve["strategy"]}


def _mb(n: float) -> str:
    return f"{n / 1e6:.2f} MB"


def _storage_rows(s: dict) -> list[tuple]:
    n, m, frames = s["cage_vertices"], s["model_vertices"], s["frames"]
    animation = s["bytes_cage_sequence"]
    return [
        ("input mesh sequence (files)", _mb(s["bytes_mesh_sequence"]), ""),
        ("input vertex positions as raw float32", _mb(s["bytes_mesh_positions_float32"]),
         f"{s['bytes_mesh_sequence'] / max(s['bytes_mesh_positions_float32'], 1):.1f}× smaller"),
        ("cage animation, export/cage_animation.h5", _mb(animation),
         f"{s['bytes_mesh_sequence'] / max(animation, 1):.1f}× smaller"),
        ("  of which the rig (H, rest cage, topology)", _mb(s["bytes_rig"]), "once"),
        ("  of which the per-frame cages", _mb(s["bytes_cages"]),
         f"{s['bytes_cages'] / frames / 1e3:.2f} kB per frame"),
        ("per-frame parameters", f"3n = {3 * n} against 3m = {3 * m}",
         f"{100 * (1 - n / m):.1f}% fewer"),
        ("USD export (mesh and cage, time-sampled)", _mb(s["bytes_usd"]),
         "export/cage_animation.usd"),
    ] + [(f"rig, export/{name} ({f['weights']} weights per vertex)", _mb(f["bytes"]),
          f"{f['rms_error_pct_diag']:.3f}% of the diagonal RMS, "
          f"{f['max_error_pct_diag']:.3f}% max from H")
         for name, f in s.get("rig_files", {}).items()]


def _timing_rows(s: dict) -> list[tuple]:
    rows = []
    for stage, t in s["jobs"].items():
        rss = t["max_rss_mb"]
        rows.append((stage, t["jobs"], round(s["seconds"][stage], 2),
                     round(t["longest_seconds"], 2), "–" if rss is None else round(rss)))
    total = sum(s["seconds"].values())
    rows.append(("all stages", sum(t["jobs"] for t in s["jobs"].values()), round(total, 2),
                 "", ""))
    return rows
