"""Multi-view scoring of regenerated meshes against a capture (the paper's Fig. 4d, 6).

Per frame: the 3-D errors against the input mesh (:func:`cagetrack.score.metrics.shape_errors`)
and, in every camera, the silhouette overlap error between the capture's silhouette and
the regenerated mesh's rasterized silhouette.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Collection

import numpy as np

from cagetrack.capture.folder import Capture
from cagetrack.capture.masks import read_observed
from cagetrack.errors import InputError
from cagetrack.geom.mesh import is_closed_oriented
from cagetrack.geom.raster import Outline, covered_box, rasterize_silhouette
from cagetrack.io.images import read_image
from cagetrack.score.metrics import shape_errors
from cagetrack.score.overlap import overlap_error
from cagetrack.score.overlays import view_overlays

log = logging.getLogger(__name__)

def render_silhouette(vertices: np.ndarray, faces: np.ndarray, camera, *,
                      closed: bool = False) -> np.ndarray:
    """The mesh's silhouette in ``camera``, exactly rasterized.

    Triangles with a corner at or behind the camera's plane are left out (they would
    project mirrored).

    Parameters
    ----------
    vertices : (m, 3) float64, scene units
    faces : (f, 3) int
    camera : cagetrack.capture.cameras.Camera
    closed : bool, keyword-only
        The faces make a closed, consistently oriented surface
        (:func:`cagetrack.geom.mesh.is_closed_oriented`): with every corner in front of
        the camera, half the triangles draw it
        (:func:`cagetrack.geom.raster.rasterize_silhouette`).

    Returns
    -------
    (height, width) bool
    """
    uv, faces, whole = _in_front(vertices, faces, camera)
    return rasterize_silhouette(uv, faces, width=camera.width, height=camera.height,
                                closed=closed and whole)


def render_window(vertices: np.ndarray, faces: np.ndarray, camera,
                  box: tuple[int, int, int, int] | None, *, outline: Outline | None = None
                  ) -> tuple[tuple[int, int, int, int] | None, np.ndarray]:
    """The mesh's silhouette in the smallest window of the image that holds it and ``box``.

    The same pixels as :func:`render_silhouette`'s in that window, at the cost of the
    window's area; outside it, that silhouette is empty.

    Parameters
    ----------
    vertices, faces, camera
        As :func:`render_silhouette`.
    box : (x0, y0, x1, y1) int or None
        Pixels to include besides the mesh's (e.g. the observed silhouette's box), inside
        the image.
    outline : cagetrack.geom.raster.Outline, keyword-only, optional
        The outline of ``faces`` when they make a closed, consistently oriented surface:
        with every corner in front of the camera, the silhouette is drawn from it.

    Returns
    -------
    window : (x0, y0, x1, y1) int or None
        Half-open pixel ranges; None when the mesh covers no pixel and ``box`` is None.
    mask : (y1 - y0, x1 - x0) bool
        The silhouette in the window ((0, 0) when ``window`` is None).
    """
    uv, faces, whole = _in_front(vertices, faces, camera)
    size = dict(width=camera.width, height=camera.height)
    drawn = outline if outline is not None and whole else None
    window = _union(box, covered_box(uv, faces, **size) if drawn is None else
                    drawn.box(uv, **size))
    if window is None:
        return None, np.zeros((0, 0), dtype=bool)
    if drawn is not None:
        return window, drawn.rasterize(uv, **size, window=window)
    return window, rasterize_silhouette(uv, faces, **size, window=window)


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """The smallest box ``(x0, y0, x1, y1)`` (half-open) holding a (h, w) bool mask's
    pixels; None for an empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    y0, y1 = int(rows[0]), int(rows[-1]) + 1
    cols = np.flatnonzero(mask[y0:y1].any(axis=0))
    return int(cols[0]), y0, int(cols[-1]) + 1, y1


def _in_front(vertices, faces, camera) -> tuple[np.ndarray, np.ndarray, bool]:
    """Projected vertices (n, 2), the faces with every corner in front of the camera, and
    whether those are all the faces."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (f, 3), got {faces.shape}")
    depth = camera.depth(vertices)
    if not depth.min(initial=np.inf) > 0.0:   # the usual case needs no look at the faces
        in_front = (depth > 0.0)[faces].all(axis=1)
        if not in_front.all():
            return camera.project(vertices), faces[in_front], False
    return camera.project(vertices), faces, True


def _union(a, b):
    """The smallest box holding boxes ``a`` and ``b`` (either may be None)."""
    if a is None or b is None:
        return a if b is None else b
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def compare_silhouettes(observed: np.ndarray, rendered: np.ndarray) -> dict:
    """Overlap error and pixel counts of one view.

    Parameters
    ----------
    observed, rendered : (h, w) bool
        The capture's and the regenerated mesh's silhouettes.

    Returns
    -------
    dict
        ``silhouette_overlap_error`` (|observed XOR rendered| / |observed|, float),
        ``observed_pixels``, ``rendered_pixels``, ``missing_pixels`` (observed only) and
        ``extra_pixels`` (rendered only), ints; the keys are camera_metrics columns.

    Raises
    ------
    ValueError
        If the shapes differ or ``observed`` is empty.
    """
    error = overlap_error(observed, rendered)  # checks shapes and emptiness
    both = np.count_nonzero(observed & rendered)
    n_observed, n_rendered = np.count_nonzero(observed), np.count_nonzero(rendered)
    return {"silhouette_overlap_error": float(error), "observed_pixels": int(n_observed),
            "rendered_pixels": int(n_rendered), "missing_pixels": int(n_observed - both),
            "extra_pixels": int(n_rendered - both)}


def camera_image(capture: Capture, camera, frame: int) -> np.ndarray | None:
    """The capture's image of ``frame`` in ``camera``, (h, w, c) uint8 (the pixels the
    overlays are drawn on), or None when the capture has no images."""
    if not capture.has("images"):
        return None
    return read_image(capture.image_path("images", camera.name, frame),
                      expect_size=(camera.width, camera.height), dtype=np.uint8)


def score_frames(capture: Capture, cameras: list, frames: list[int], regenerated: np.ndarray,
                 truth: np.ndarray | None, faces: np.ndarray, *,
                 template: np.ndarray | None = None,
                 overlay_views: Collection[tuple[int, str]] = (),
                 on_overlays: Callable[[int, str, dict], None] | None = None
                 ) -> tuple[list[dict], list[dict]]:
    """Score frames in every camera; draw overlays for chosen views.

    Parameters
    ----------
    capture : Capture
    cameras : list of cagetrack.capture.cameras.Camera
    frames : list of int
        Frame numbers, F of them.
    regenerated : (F, m, 3) float64, scene units
        Meshes regenerated from the fitted cages.
    truth : (F, m, 3) float64, scene units, or None
        The meshes in correspondence of the same frames (fit: the input frames; track:
        the ground truth); None for a tracked capture without ground truth: no vertex
        errors, and edge and volume variations against ``template``.
    faces : (f, 3) int
        Their shared triangles.
    template : (m, 3) float64, scene units, keyword-only
        The template; required when ``truth`` is None.
    overlay_views : collection of (frame, camera name), keyword-only
        Views whose overlays (:func:`cagetrack.score.overlays.view_overlays`) are drawn.
    on_overlays : callable(frame, camera name, {kind: image}), keyword-only
        Receives each view's overlays (e.g. to write them), so they are not all held
        in memory; required when ``overlay_views`` is not empty.

    Returns
    -------
    frame_rows : list of dict
        One ``frame_metrics`` row per frame (``schemas/metrics.schema.yaml``).
    camera_rows : list of dict
        One ``camera_metrics`` row per frame and camera.

    Raises
    ------
    ValueError
        For arrays of the wrong shape.
    InputError
        For unreadable silhouettes (:func:`cagetrack.capture.masks.read_observed`), or a
        frame whose silhouette is empty in every camera. A view with an empty silhouette
        (the subject out of that camera's view) is left out: no camera row, and not in
        the frame's means.
    """
    regenerated = np.asarray(regenerated, dtype=np.float64)
    if regenerated.ndim != 3 or regenerated.shape[0] != len(frames):
        raise ValueError(f"regenerated must be ({len(frames)}, m, 3), got {regenerated.shape}")
    overlay_views = set(overlay_views)
    if overlay_views and on_overlays is None:
        raise ValueError("on_overlays is required to receive the overlays of overlay_views")
    if truth is None:
        if template is None:
            raise ValueError("without truth, the template is needed for the variations")
        truth = np.broadcast_to(np.asarray(template, dtype=np.float64), regenerated.shape)
        vertex_errors = False
    else:
        vertex_errors = True
    errors = shape_errors(regenerated, truth, faces)  # checks the shapes of both
    skipped = errors["degenerate_edges"]
    if skipped.any():
        log.warning("%d of %d frames have zero-length edges in the reference mesh (up to %d "
                    "a frame): left out of their edge-length variation",
                    int((skipped > 0).sum()), len(frames), int(skipped.max()))
    outline = Outline(faces) if is_closed_oriented(faces) else None
    frame_rows, camera_rows = [], []
    for k, frame in enumerate(frames):
        view_errors = []
        for cam in cameras:
            observed = read_observed(capture, cam, frame)
            # Both silhouettes are empty outside the window: the counts are the whole
            # image's.
            box = mask_box(observed)
            window, rendered = render_window(regenerated[k], faces, cam, box, outline=outline)
            if box is not None:
                x0, y0, x1, y1 = window
                scores = compare_silhouettes(observed[y0:y1, x0:x1], rendered)
                view_errors.append(scores["silhouette_overlap_error"])
                camera_rows.append({"frame": frame, "camera": cam.name, **scores})
            else:
                log.warning("frame %d, camera %s: the silhouette is empty; the view is not "
                            "scored", frame, cam.name)
            if (frame, cam.name) in overlay_views:
                whole = np.zeros_like(observed)
                if window is not None:
                    x0, y0, x1, y1 = window
                    whole[y0:y1, x0:x1] = rendered
                on_overlays(frame, cam.name, view_overlays(
                    cam, regenerated[k], faces, observed, whole,
                    image=camera_image(capture, cam, frame)))
        if not view_errors:
            raise InputError(capture.root / "capture.yaml",
                             f"frame {frame}: every camera's silhouette is empty: there is "
                             "no view to score it in")
        frame_rows.append({"frame": frame,
                           **{key: float(errors[key][k]) if vertex_errors else None
                              for key in ("rms_error", "max_error")},
                           **{key: float(errors[key][k]) for key in
                              ("edge_length_variation", "volume_variation")},
                           "silhouette_overlap_error": float(np.mean(view_errors)),
                           "silhouette_overlap_error_max": float(np.max(view_errors)),
                           "tracking_misfit": None})
    return frame_rows, camera_rows


def draw_view(capture: Capture, camera, frame: int, vertices: np.ndarray, faces: np.ndarray,
              *, cage: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """The overlays of one view from the capture and a regenerated mesh.

    Reads the view's silhouette and image, rasterizes the mesh and draws
    :func:`cagetrack.score.overlays.view_overlays` (with the cage panel when ``cage``,
    ``((n, 3) float64 positions, (k, 3) int triangles)``, is given).

    Returns
    -------
    dict of str to (h', w', 3) uint8 RGB
    """
    observed = read_observed(capture, camera, frame)
    rendered = render_silhouette(vertices, faces, camera)
    return view_overlays(camera, vertices, faces, observed, rendered,
                         image=camera_image(capture, camera, frame), cage=cage)
