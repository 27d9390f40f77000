"""The report's plots as PNG bytes: metrics against frame, and the per-view heatmap."""

from __future__ import annotations

import io

import numpy as np


def metric_plots(frame_rows: list[dict], camera_rows: list[dict], units: str) -> bytes:
    """Per-frame curves of every metric (the paper's Fig. 6), as PNG bytes.

    Panels: silhouette overlap error (every camera, and the mean over cameras), edge-length
    variation, volume variation (signed), RMS and max vertex error, and beside them the
    tracker's own misfit (``tracking_misfit``) where the rows have it.
    """
    plt = _pyplot()
    frames = np.array([r["frame"] for r in frame_rows])
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    ax = axes[0]
    for camera, errors in _per_camera(camera_rows).items():
        ax.plot(errors[:, 0], 100 * errors[:, 1], lw=0.8, alpha=0.6, label=f"camera {camera}")
    ax.plot(frames, [100 * r["silhouette_overlap_error"] for r in frame_rows], lw=2.2,
            color="black", label="mean over cameras")
    ax.set_ylabel("silhouette overlap\nerror (%)")
    ax.legend(fontsize=7, ncol=5, loc="upper left")
    axes[1].plot(frames, [100 * r["edge_length_variation"] for r in frame_rows], color="C0")
    axes[1].set_ylabel("edge-length\nvariation (%)")
    axes[2].plot(frames, [100 * r["volume_variation"] for r in frame_rows], color="C3")
    axes[2].axhline(0.0, color="grey", lw=0.8)
    axes[2].set_ylabel("volume\nvariation (%)")
    if all(r["rms_error"] is not None for r in frame_rows):
        axes[3].plot(frames, [r["rms_error"] for r in frame_rows], label="RMS", color="C2")
        axes[3].plot(frames, [r["max_error"] for r in frame_rows], label="max", color="C1")
        axes[3].legend(fontsize=8)
    else:
        axes[3].text(0.5, 0.5, "no ground truth: vertex errors not measured",
                     transform=axes[3].transAxes, ha="center", va="center")
    axes[3].set_ylabel(f"vertex error\n({units})")
    misfit = [(r["frame"], r.get("tracking_misfit")) for r in frame_rows]
    misfit = [(f, m) for f, m in misfit if m is not None]
    if misfit:
        own = axes[3].twinx()
        own.plot(*zip(*[(f, 100 * m) for f, m in misfit]), color="C4", lw=1.0,
                 label="tracker's own misfit")
        own.set_ylabel("tracker's misfit (%)", color="C4")
        own.legend(fontsize=8, loc="upper right")
    axes[3].set_xlabel("frame")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _png(fig)


def view_heatmap(camera_rows: list[dict]) -> bytes:
    """Silhouette overlap error of every view (frames across, cameras down), PNG bytes."""
    plt = _pyplot()
    frames, cameras, errors = view_grid(camera_rows)
    fig, ax = plt.subplots(figsize=(10, 0.35 * len(cameras) + 1.2))
    image = ax.imshow(100 * errors, aspect="auto", cmap="magma_r", interpolation="nearest",
                      extent=(frames[0] - 0.5, frames[-1] + 0.5, len(cameras) - 0.5, -0.5))
    ax.set_yticks(range(len(cameras)), [f"camera {c}" for c in cameras], fontsize=8)
    ax.set_xlabel("frame")
    fig.colorbar(image, ax=ax, label="silhouette overlap error (%)", pad=0.01)
    return _png(fig)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # no display: plots are only written to files
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    _pyplot().close(fig)
    return buf.getvalue()


def view_grid(camera_rows: list[dict]) -> tuple[np.ndarray, list[str], np.ndarray]:
    """The silhouette overlap error of every view as a grid.

    Returns
    -------
    frames : (F,) float64
        Every frame with a scored view, ascending.
    cameras : list of str
        In capture order.
    errors : (len(cameras), F) float64
        NaN for a view that was not scored (its silhouette is empty).
    """
    per_camera = _per_camera(camera_rows)
    frames = np.unique(np.concatenate([e[:, 0] for e in per_camera.values()]))
    errors = np.full((len(per_camera), len(frames)), np.nan)
    for row, e in enumerate(per_camera.values()):
        errors[row, np.searchsorted(frames, e[:, 0])] = e[:, 1]
    return frames, list(per_camera), errors


def _per_camera(camera_rows: list[dict]) -> dict[str, np.ndarray]:
    """{camera: (frames, 2) array of (frame, error)} in capture and frame order."""
    out: dict[str, list] = {}
    for r in camera_rows:
        out.setdefault(r["camera"], []).append((r["frame"], r["silhouette_overlap_error"]))
    return {c: np.array(sorted(v), dtype=np.float64) for c, v in out.items()}

