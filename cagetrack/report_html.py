"""The report page: one self-contained HTML file (plots and overlays inlined as PNG)."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np

PLOTS = [("rms_error", "RMS vertex error"), ("max_error", "max vertex error"),
         ("edge_length_variation", "edge-length variation"),
         ("volume_variation", "volume variation"),
         ("silhouette_overlap_error", "silhouette overlap error")]


def _png_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def metric_plots(frame_rows: list[dict], units: str) -> bytes:
    """Per-frame curves of every metric (the paper's Fig. 6), as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = np.array([r["frame"] for r in frame_rows])
    fig, axes = plt.subplots(len(PLOTS), 1, figsize=(8, 2.0 * len(PLOTS)), sharex=True)
    for ax, (key, label) in zip(axes, PLOTS):
        ax.plot(frames, [r[key] for r in frame_rows], lw=1.2, marker=".", ms=3)
        unit = f" ({units})" if key.endswith("_error") and key != "silhouette_overlap_error" else ""
        ax.set_ylabel(label + unit, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("frame")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def _table(rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def render_report(summary: dict, frame_rows: list[dict], camera_rows: list[dict],
                  overlays: list[Path]) -> str:
    """The HTML page of a run.

    Parameters
    ----------
    summary : dict
        summary.json's content.
    frame_rows, camera_rows : list of dict
        Per-frame and per-(frame, camera) scores.
    overlays : list of Path
        Overlay PNGs to show (named ``cam<name>_frame<NNNN>_<kind>.png``).
    """
    u = summary["units"]
    key_rows = [
        ("capture", summary["capture"]), ("frames", str(summary["frames"])),
        ("cameras", str(summary["cameras"])),
        ("model / cage vertices", f"{summary['model_vertices']} / {summary['cage_vertices']}"),
        ("constraints", f"{100 * summary['constraint_fraction']:.3g}% of the vertices, "
                        f"seed {summary['seed']}"),
        ("Laplacian weight", f"{summary['laplacian_weight']:g}"),
        ("RMS error", f"{summary['rms_error']:.4g} {u} ({summary['rms_error_pct_diag']:.3f}% "
                      "of the diagonal)"),
        ("max error", f"{summary['max_error']:.4g} {u}"),
        ("edge-length variation", f"{summary['edge_length_variation']:.4f}"),
        ("volume variation (RMS)", f"{summary['volume_variation']:.4f}"),
        ("silhouette overlap error", f"{summary['silhouette_overlap_error']:.4f}"),
        ("mesh sequence", f"{summary['bytes_mesh_sequence'] / 1e6:.2f} MB"),
        ("cage animation", f"{summary['bytes_cage_sequence'] / 1e6:.2f} MB "
                           f"({summary['bytes_mesh_sequence'] / max(summary['bytes_cage_sequence'], 1):.1f}× smaller)"),
    ]
    timing = [(k, f"{v:.2f} s") for k, v in summary["seconds"].items()]
    worst = sorted(camera_rows, key=lambda r: -r["silhouette_overlap_error"])[:10]
    worst_rows = [(f"frame {int(r['frame'])}, camera {r['camera']}",
                   f"{r['silhouette_overlap_error']:.4f}") for r in worst]
    figures = "".join(
        f'<figure><img src="{_png_uri(p.read_bytes())}" alt="{html.escape(p.stem)}">'
        f"<figcaption>{html.escape(p.stem)}</figcaption></figure>" for p in overlays)
    plot = _png_uri(metric_plots(frame_rows, u))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>cagetrack report: {html.escape(summary['capture'])}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 70em; }}
table {{ border-collapse: collapse; margin-bottom: 1.5em; }}
th, td {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }}
figure {{ display: inline-block; margin: 0.4em; }} figure img {{ max-width: 22em; }}
figcaption {{ font-size: 0.8em; color: #555; }}
</style></head><body>
<h1>cagetrack report: {html.escape(summary['capture'])}</h1>
<h2>Summary</h2>{_table(key_rows)}
<h2>Per-frame metrics</h2><img src="{plot}" alt="per-frame metrics">
<h2>Worst frames and cameras (silhouette overlap error)</h2>{_table(worst_rows)}
<h2>Overlays</h2>
<p>Overlap: white = agreement, red = observed only (missing), blue = rendered only (extra).
Wireframe: the regenerated mesh projected on the camera image.</p>
{figures or '<p>No overlays were requested.</p>'}
<h2>Timings (wall clock, all jobs of a stage)</h2>{_table(timing)}
</body></html>
"""
