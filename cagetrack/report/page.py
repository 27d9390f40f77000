"""The report page: one self-contained HTML file (plots and pictures inlined).

Sections: the capture and settings, the summary, per-frame curves of every metric (the
paper's Fig. 6) and the silhouette error of every view, the worst views with the
paper's Fig. 4 pictures (cage, wireframe, overlap), the wireframe and overlap pictures
of evenly spaced frames in every camera (Fig. 7), the storage comparison and the stage
timings. Pictures are inlined as JPEG thumbnails, plots as PNG, so the page needs no
other file and opens anywhere.
"""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

import cv2
import numpy as np

from cagetrack.errors import InputError
from cagetrack.report.plots import metric_plots, view_heatmap

SECTIONS = (("settings", "Capture and settings"), ("summary", "Summary"),
            ("curves", "Per-frame metrics (Fig. 6)"),
            ("worst", "Worst views (Fig. 4)"), ("overlays", "Overlays (Fig. 7)"),
            ("storage", "Storage"), ("timings", "Timings"))


_GRID_HEIGHT = 240     # px of a Fig. 7 thumbnail
_WORST_HEIGHT = 560    # px of a worst-view picture
_JPEG_QUALITY = 90
_WORST_FRAMES = 5      # frames listed per metric in the worst-frames table
_CAPTIONS = {"cage": "cage over the regenerated mesh",
             "wireframe": "regenerated mesh on the image",
             "overlap": "silhouette overlap"}


def render_figures(frame_rows: list[dict], camera_rows: list[dict], *, units: str,
                   camera_names: list[str], worst: list[tuple[dict, dict]],
                   grid: dict[tuple[int, str], dict[str, Path]], max_grid_frames: int = 6
                   ) -> dict[str, str]:
    """The page's plots and pictures as HTML fragments: the slow part of the report,
    done before the report's own time is taken for :func:`render_report`.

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

    Returns
    -------
    dict of str
        ``curves``, ``heatmap``, ``worst``, ``overlays``.

    Raises
    ------
    InputError
        If an overlay file cannot be read.
    """
    return {
        "curves": _img(_png_uri(metric_plots(frame_rows, camera_rows, units)),
                       "per-frame metrics"),
        "heatmap": _img(_png_uri(view_heatmap(camera_rows)), "silhouette overlap error per view"),
        "worst": _worst_pictures(worst),
        "overlays": _grid_section(camera_names, grid, max_grid_frames),
    }


def render_report(summary: dict, capture: dict, frame_rows: list[dict],
                  figures: dict[str, str], *, player: dict | None = None) -> str:
    """The HTML page of a run.

    Parameters
    ----------
    summary : dict
        summary.json's content.
    capture : dict
        capture.json of the check stage (for the capture's folder).
    frame_rows : list of dict
        ``frame_metrics`` rows.
    figures : dict of str
        :func:`render_figures` of the run.
    player : dict, keyword-only, optional
        The player page's statistics (``bytes``, ``k``, ``rms``, ``max``, ``diagonal``,
        :func:`cagetrack.report.player.build_player`): the summary links to
        ``player.html`` beside the report and states what its compression costs.

    Returns
    -------
    str
    """
    name = html.escape(summary["capture"])
    body = {
        "settings": _table(_settings_rows(summary, capture)),
        "summary": _player_link(player) + _table(_summary_rows(summary)),
        "curves": _curves_section(summary, figures),
        "worst": "<h3>Worst frames per metric</h3>"
                 + _table(_worst_frames_rows(frame_rows), ("metric", "frames (value), worst first"))
                 + figures["worst"],
        "overlays": figures["overlays"],
        "storage": _table(_storage_rows(summary), ("", "size", "against the input files")),
        "timings": _timings_section(summary),
    }
    nav = " · ".join(f'<a href="#{key}">{html.escape(title)}</a>' for key, title in SECTIONS)
    sections = "\n".join(f'<section id="{key}"><h2>{html.escape(title)}</h2>{body[key]}'
                         "</section>" for key, title in SECTIONS)
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>cagetrack report: {name}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5em 2em; max-width: 96em; color: #222; }}
nav {{ margin-bottom: 1em; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.2em; }}
th, td {{ border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; vertical-align: top; }}
td.num {{ text-align: right; font-variant-numeric: tabular-nums; }}
figure {{ display: inline-block; margin: 0.3em; vertical-align: top; }}
figcaption {{ font-size: 0.8em; color: #555; }}
.row {{ display: flex; flex-wrap: wrap; align-items: flex-start; gap: 0.3em; }}
.note {{ color: #555; font-size: 0.9em; }}
table.grid td, table.grid th {{ border: none; padding: 2px; text-align: center; }}
</style></head><body>
<h1>cagetrack report: {name}</h1>
<nav>{nav}</nav>
{sections}
</body></html>
"""


def _img(uri: str, alt: str, size: tuple[int, int] | None = None) -> str:
    dims = f' width="{size[0]}" height="{size[1]}"' if size else ""
    return f'<img src="{uri}" alt="{html.escape(alt)}"{dims}>'


def _png_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _thumbnail(bgr: np.ndarray, height: int) -> tuple[str, tuple[int, int]]:
    """A JPEG data URI of an image scaled down to ``height`` px (never up), and its size."""
    h, w = bgr.shape[:2]
    if h > height:
        w, h = max(1, round(w * height / h)), height
        bgr = cv2.resize(bgr, (w, h), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, _JPEG_QUALITY])
    if not ok:
        raise ValueError(f"cannot encode a {bgr.shape} image as JPEG")
    return "data:image/jpeg;base64," + base64.b64encode(data.tobytes()).decode("ascii"), (w, h)


def _file_thumbnail(path: str | os.PathLike, height: int) -> tuple[str, tuple[int, int]]:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(path, "cannot read overlay picture")
    return _thumbnail(bgr, height)


def _table(rows: list[tuple], header: tuple | None = None) -> str:
    """An HTML table; cells are escaped, numbers right-aligned."""
    def cell(tag, value):
        cls = ' class="num"' if isinstance(value, (int, float)) else ""
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        return f"<{tag}{cls}>{html.escape(text)}</{tag}>"

    head = "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>" \
        if header else ""
    body = "".join("<tr>" + cell("th", r[0]) + "".join(cell("td", v) for v in r[1:]) + "</tr>"
                   for r in rows)
    return f"<table>{head}{body}</table>"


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
        *(_fit_rows(s) if s["mode"] == "fit" else _track_rows(s.get("track_options", {}))),
    ]


def _track_rows(options: dict) -> list[tuple]:
    lost, bad = options.get("lost_frames", []), options.get("unrecovered_frames", [])
    return [("tracker", ", ".join(f"{k} {v}" for k, v in options.items()
                                  if not isinstance(v, (dict, list)))),
            ("lost frames", f"{len(lost)} ({', '.join(map(str, lost[:20]))}"
                            f"{', …' if len(lost) > 20 else ''}), {len(bad)} not recovered"
             if lost else "none")]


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


def _player_link(player: dict | None) -> str:
    if player is None:
        return ""
    d = player["diagonal"]
    return (f'<p><a href="player.html"><b>Play the animation</b></a> (player.html, '
            f"{_mb(player['bytes'])}, one self-contained page): every frame regenerated in "
            f"the browser from the cages and H kept at {player['k']} weights per vertex, "
            f"which costs {100 * player['rms'] / d:.3f}% of the diagonal RMS and "
            f"{100 * player['max'] / d:.3f}% at most against export/cage_animation.h5.</p>")


def _vertex_error_rows(s: dict) -> list[tuple]:
    u, drift = s["units"], s.get("drift_pct_diag")
    rows = [("RMS vertex error", f"{s['rms_error']:.4g} {u} ({s['rms_error_pct_diag']:.3f}% "
                                 "of the template's diagonal)"),
            ("max vertex error", f"{s['max_error']:.4g} {u}")]
    if drift:
        rows.append(("drift", f"{drift['first_tenth']:.3f}% of the diagonal in the first "
                              f"tenth of the frames, {drift['last_tenth']:.3f}% in the last "
                              f"({drift['slope_per_100_frames']:+.3f}% per 100 frames)"))
    return rows


def _curves_section(s: dict, figures: dict[str, str]) -> str:
    return (figures["curves"]
            + '<p class="note">Silhouette overlap error: |observed XOR rendered| / |observed| '
              "per camera. Edge-length variation: mean over edges of |l − l*| / l*. Volume "
              "variation: (V − V*) / V*. All against the input frames.</p>"
            + "<h3>Silhouette overlap error of every view</h3>" + figures["heatmap"]
            + "<h3>Per camera</h3>"
            + _table([(f"camera {c}", f"{100 * e:.2f}%") for c, e in
                      s["silhouette_overlap_error_per_camera"].items()],
                     ("camera", "mean silhouette overlap error")))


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


def _worst_pictures(worst: list[tuple[dict, dict]]) -> str:
    if not worst:
        return "<p>No worst views were requested (config report_worst_views = 0).</p>"
    parts = ['<p class="note">The views with the largest silhouette overlap error, at '
             "most one per frame. Orange: the fitted cage over the flat-shaded "
             "regenerated mesh (Fig. 4a–b); green: the regenerated mesh on the camera "
             "image (Fig. 4c); overlap: green = agreement, red = observed only "
             "(missing), blue = rendered only (extra) (Fig. 4d).</p>"]
    for rank, (view, pictures) in enumerate(worst, start=1):
        figures = []
        for kind in ("cage", "wireframe", "overlap"):
            if kind in pictures:
                uri, size = _thumbnail(cv2.cvtColor(pictures[kind], cv2.COLOR_RGB2BGR),
                                       _WORST_HEIGHT)
                alt = f"frame {view['frame']} camera {view['camera']} {kind}"
                figures.append(f"<figure>{_img(uri, alt, size)}<figcaption>"
                               f"{html.escape(_CAPTIONS[kind])}</figcaption></figure>")
        parts.append(f"<h3>{rank}. frame {view['frame']}, camera {html.escape(view['camera'])}: "
                     f"{100 * view['silhouette_overlap_error']:.2f}%</h3>"
                     f'<div class="row">{"".join(figures)}</div>')
    return "".join(parts)


def _grid_section(camera_names: list[str], grid: dict, max_frames: int) -> str:
    """Fig. 7: per frame a row of wireframes and a row of overlaps, a column per camera."""
    frames = sorted({frame for frame, _ in grid})
    if not frames:
        return "<p>No overlays were requested (config overlay_frames = 0).</p>"
    count = min(max_frames, len(frames))
    shown = [frames[round(i * (len(frames) - 1) / max(count - 1, 1))] for i in range(count)]
    cameras = [c for c in camera_names if any((f, c) in grid for f in frames)]
    parts = ['<p class="note">Per frame: the regenerated mesh\'s wireframe on the camera '
             "image, then the silhouette overlap (green = agreement, red = observed only, "
             "blue = rendered only), one column per camera, as in the paper's Fig. 7. "
             "Full-size pictures are in scores/&lt;chunk&gt;/overlays/.</p>"]
    if len(shown) < len(frames):
        parts.append(f'<p class="note">{len(shown)} of the {len(frames)} overlay frames are '
                     "shown.</p>")
    rows = ["<tr><th></th>" + "".join(f"<th>camera {html.escape(c)}</th>" for c in cameras)
            + "</tr>"]
    for frame in shown:
        for kind in ("wireframe", "overlap"):
            label = (f'<th rowspan="2">frame {frame}</th>' if kind == "wireframe" else "")
            cells = []
            for camera in cameras:
                path = grid.get((frame, camera), {}).get(kind)
                if path is None:
                    cells.append("<td></td>")
                    continue
                uri, size = _file_thumbnail(path, _GRID_HEIGHT)
                cells.append(f"<td>{_img(uri, f'frame {frame} camera {camera} {kind}', size)}"
                             "</td>")
            rows.append(f"<tr>{label}{''.join(cells)}</tr>")
    parts.append(f'<table class="grid">{"".join(rows)}</table>')
    return "".join(parts)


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


def _timings_section(s: dict) -> str:
    rows = []
    for stage, t in s["jobs"].items():
        rss = t["max_rss_mb"]
        rows.append((stage, t["jobs"], round(s["seconds"][stage], 2),
                     round(t["longest_seconds"], 2), "–" if rss is None else round(rss)))
    total = sum(s["seconds"].values())
    rows.append(("all stages", sum(t["jobs"] for t in s["jobs"].values()), round(total, 2),
                 "", ""))
    return (_table(rows, ("stage", "jobs", "seconds (all jobs)", "slowest job (s)",
                          "peak memory (MB)"))
            + '<p class="note">Wall-clock seconds from Snakemake\'s benchmark files; jobs of '
              "one stage run in parallel, so the run takes less than the sum. The report's "
              "own time stops before this page is written.</p>")

