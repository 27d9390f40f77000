"""The overlay pictures of one view (a frame in a camera), cropped to the subject.

Kinds, as in the paper:

- ``wireframe``: the regenerated mesh's edges projected on the camera image (Fig. 7,
  rows 1 and 3; Fig. 4c); over the observed silhouette in grey when there is no image;
- ``overlap``: the silhouettes' agreement (green), missing (red: observed only) and
  extra (blue: rendered only) over the dimmed image (Fig. 4d; Fig. 7, rows 2 and 4);
- ``cage``: the fitted cage's edges over the flat-shaded regenerated mesh (Fig. 4a-b).

A person is a small part of a 1600x1200 view, so every picture of a view is cropped to
the same box around both silhouettes (and the cage), widened by a margin.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from cagetrack.geom.raster import render_shaded
from cagetrack.score.overlap import overlap_overlay, wireframe_overlay

KINDS = ("wireframe", "overlap", "cage")
_MESH_COLOR = (0, 255, 0)
_MESH_OPACITY = 0.6   # the mesh's dense wireframe lets the image show through
_CAGE_COLOR = (255, 140, 0)
_CAGE_BACKGROUND = 235       # light grey behind the shaded mesh of the cage panel
_GREY_OUTSIDE, _GREY_OBSERVED = 32, 96  # wireframe background when there is no image
_NAME = re.compile(r"cam(?P<camera>.+)_frame(?P<frame>\d+)_(?P<kind>[a-z]+)\.png")


def crop_box(mask: np.ndarray, *, points: np.ndarray | None = None, margin: float = 0.1,
             min_margin: int = 16) -> tuple[int, int, int, int]:
    """Box around a mask's pixels and some points, widened, clipped to the image.

    Parameters
    ----------
    mask : (h, w) bool
    points : (n, 2) float64, pixels, optional
        Extra points to include (non-finite ones are ignored).
    margin : float
        Widening on each side, as a fraction of the box's larger side.
    min_margin : int
        Least widening on each side, pixels.

    Returns
    -------
    (x0, y0, x1, y1) int
        Half-open pixel ranges ``[x0, x1) x [y0, y1)``; the whole image when there is
        nothing to include.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"mask must be (h, w), got {mask.shape}")
    h, w = mask.shape
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    lo = [cols[0], rows[0]] if rows.size else [np.inf, np.inf]
    hi = [cols[-1] + 1, rows[-1] + 1] if rows.size else [-np.inf, -np.inf]
    if points is not None:
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2:
            raise ValueError(f"points must be (n, 2), got {points.shape}")
        points = points[np.isfinite(points).all(axis=1)]
        if points.size:
            lo = np.minimum(lo, np.floor(points.min(axis=0)))
            hi = np.maximum(hi, np.floor(points.max(axis=0)) + 1)
    if not np.isfinite(lo).all():
        return 0, 0, w, h
    pad = max(min_margin, int(np.ceil(margin * np.max(np.subtract(hi, lo)))))
    x0, y0 = (int(max(v - pad, 0)) for v in lo)
    x1, y1 = int(min(hi[0] + pad, w)), int(min(hi[1] + pad, h))
    if x0 >= x1 or y0 >= y1:  # everything off-screen
        return 0, 0, w, h
    return x0, y0, x1, y1


def view_overlays(camera, vertices: np.ndarray, faces: np.ndarray, observed: np.ndarray,
                  rendered: np.ndarray, *, image: np.ndarray | None = None,
                  cage: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """The overlay pictures of one view, all cropped to one box.

    Parameters
    ----------
    camera : cagetrack.capture.cameras.Camera
    vertices : (m, 3) float64, scene units
        The regenerated mesh.
    faces : (f, 3) int
    observed, rendered : (camera.height, camera.width) bool
        The capture's and the mesh's silhouettes.
    image : (camera.height, camera.width, c) float [0, 1] or uint8, optional
        The camera's image of the frame.
    cage : ((n, 3) float64 positions, (k, 3) int triangles), optional
        The fitted cage of the frame; adds the ``cage`` picture.

    Returns
    -------
    dict
        ``wireframe``, ``overlap`` and, with ``cage``, ``cage``: (h', w', 3) uint8 RGB.
    """
    shape = (camera.height, camera.width)
    observed = np.asarray(observed, dtype=bool)
    rendered = np.asarray(rendered, dtype=bool)
    if observed.shape != shape or rendered.shape != shape:
        raise ValueError(f"silhouettes must be {shape}, got {observed.shape} and "
                         f"{rendered.shape}")
    if image is not None and np.shape(image)[:2] != shape:
        raise ValueError(f"image must be {shape} (+ channels), got {np.shape(image)}")
    vertices = np.asarray(vertices, dtype=np.float64)
    uv = camera.project(vertices)
    cage_uv = None if cage is None else camera.project(cage[0])
    x0, y0, x1, y1 = crop_box(observed | rendered, points=cage_uv)
    crop = np.s_[y0:y1, x0:x1]
    origin = np.array([x0, y0], dtype=np.float64)
    observed, rendered = observed[crop], rendered[crop]
    if image is not None:
        image = np.asarray(image)[crop]
        background = image
    else:
        background = np.where(observed, _GREY_OBSERVED, _GREY_OUTSIDE).astype(np.uint8)
    out = {"wireframe": wireframe_overlay(background, uv - origin, faces, color=_MESH_COLOR,
                                          opacity=_MESH_OPACITY),
           "overlap": overlap_overlay(observed, rendered, image=image)}
    if cage is not None:
        tri = vertices[np.asarray(faces)]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])   # world frame
        shaded = render_shaded(uv - origin, camera.depth(vertices), normals, faces,
                               width=x1 - x0, height=y1 - y0,
                               background=np.full((y1 - y0, x1 - x0, 3), _CAGE_BACKGROUND,
                                                  dtype=np.uint8),
                               light_dir=camera.center - vertices.mean(axis=0))
        out["cage"] = wireframe_overlay(shaded, cage_uv - origin, cage[1], color=_CAGE_COLOR,
                                        thickness=2)
    return out


def overlay_name(frame: int, camera: str, kind: str) -> str:
    """File name of an overlay picture: ``cam<camera>_frame<NNNN>_<kind>.png``."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return f"cam{camera}_frame{frame:04d}_{kind}.png"


def parse_overlay_name(name: str) -> tuple[int, str, str] | None:
    """``(frame, camera, kind)`` of an :func:`overlay_name`, or None for other names."""
    match = _NAME.fullmatch(name)
    if match is None or match["kind"] not in KINDS:
        return None
    return int(match["frame"]), match["camera"], match["kind"]


def find_overlays(folders: list[str | os.PathLike]) -> dict[tuple[int, str], dict[str, Path]]:
    """The overlay pictures in some folders, ``{(frame, camera): {kind: path}}``.

    Files not named by :func:`overlay_name` are ignored; missing folders hold none.
    """
    found: dict[tuple[int, str], dict[str, Path]] = {}
    for path in sorted(p for folder in folders for p in Path(folder).glob("*.png")):
        parsed = parse_overlay_name(path.name)
        if parsed is not None:
            frame, camera, kind = parsed
            found.setdefault((frame, camera), {})[kind] = path
    return found
