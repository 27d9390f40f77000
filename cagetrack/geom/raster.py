"""Rasterize projected triangle meshes: silhouettes, depth buffers and flat-shaded images.

A pixel belongs to a triangle when its centre lies inside the closed triangle (OpenCV
pixel convention: pixel ``(x, y)`` has its centre at ``(x, y)``). The silhouette is the
union over all triangles, however they overlap.

All three scan-convert all triangles at once with numpy: per triangle and pixel row,
the span between its two edges. OpenCV is avoided on purpose: ``cv2.fillPoly`` with many
triangles fills by the even-odd rule and punches holes where triangles overlap, and
``cv2.fillConvexPoly`` also paints every pixel its outline touches, growing each
triangle by up to ~0.7 px (a ~0.5 px dilation of the silhouette, 0.4% of the area of a
350k-pixel silhouette). The span method is exact and, at 20k triangles on a 1600x1200
image, about as fast as one ``fillConvexPoly`` call per triangle. A silhouette can be
drawn in a window of the image only, and that of a closed surface from its
:class:`Outline`, at the cost of the outline's rows instead of every triangle's.
"""

from __future__ import annotations

import numpy as np

from cagetrack.geom.mesh import is_closed_oriented
from cagetrack.geom.scanline import (check_finite_used, checked_projection, checked_window,
                                     fill_runs, run_pixels, signed_turn, triangle_spans)

_AMBIENT = 0.25  # shade of faces lit edge-on, so no face renders black


def rasterize_silhouette(uv: np.ndarray, faces: np.ndarray, *, width: int,
                         height: int, closed: bool = False,
                         window: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Union of the projected triangles.

    Of a closed surface seen from outside, the triangles of either projected orientation
    alone cover it all: every ray into the surface crosses it inwards and outwards (its
    winding number goes up and back down). With ``closed``, only those of one
    orientation are drawn, half the work for the same silhouette.

    Parameters
    ----------
    uv : (n, 2) float64, pixels
        Projected vertex positions; parts outside the image are clipped. Vertices behind
        the camera project to mirrored positions: leave their triangles out of ``faces``.
    faces : (f, 3) int
        Vertex indices of each triangle; winding does not matter.
    width, height : int
        Image size in pixels.
    closed : bool, keyword-only
        The faces make a closed, consistently oriented surface
        (:func:`cagetrack.geom.mesh.is_closed_oriented`) that lies entirely in front of
        the camera (so the camera is outside it).
    window : (x0, y0, x1, y1) int, keyword-only, optional
        Only the pixels ``[x0, x1) x [y0, y1)`` of the image, inside it: the same pixels
        as the whole image's silhouette there, at the cost of the window's area (the
        triangles are clipped to it, not moved).

    Returns
    -------
    (height, width) bool, or (y1 - y0, x1 - x0) with ``window``
        True where a pixel centre lies inside at least one triangle.

    Raises
    ------
    ValueError
        For wrong shapes, out-of-range face indices or non-finite ``uv`` at a used vertex.
    """
    uv, faces = checked_projection(uv, faces, width, height)
    check_finite_used(uv, faces)
    window = checked_window(window, width, height)
    if closed:
        faces = faces[signed_turn(uv, faces) >= 0.0]        # edge-on ones too: no gap
    return fill_runs(window, (run for _, *run in triangle_spans(uv, faces, window)))


class Outline:
    """A closed, consistently oriented triangle mesh's edges, for its silhouettes.

    Of such a surface in front of the camera, ``rasterize_silhouette(..., closed=True)``
    draws the triangles of one orientation; along a pixel row, those that share an edge
    abut there (both evaluate it alike), so the row's pixels are those between the
    crossings of the outline, the edges between triangles of both orientations: a few
    edges' crossings instead of every triangle's rows, the same pixels. A view where a
    vertex lies on a pixel row or a triangle is seen edge-on (where that abutting does not
    hold) is drawn triangle by triangle.

    Parameters
    ----------
    faces : (f, 3) int
        Triangles making a closed, consistently oriented surface
        (:func:`cagetrack.geom.mesh.is_closed_oriented`).

    Raises
    ------
    ValueError
        If they do not.
    """

    def __init__(self, faces: np.ndarray):
        faces = np.asarray(faces)
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu" or \
                not is_closed_oriented(faces):
            raise ValueError("faces must be (f, 3) integers making a closed, consistently "
                             "oriented surface")
        self.faces = faces.astype(np.int64)
        tail, head = self.faces.ravel(), self.faces[:, [1, 2, 0]].ravel()
        n = int(self.faces.max()) + 1
        # Each edge twice, once each way: pairs of neighbours in the order of its key.
        order = np.argsort(np.minimum(tail, head) * n + np.maximum(tail, head),
                           kind="stable").reshape(-1, 2)
        self.edges = np.stack([tail[order[:, 0]], head[order[:, 0]]], axis=1)
        self.sides = order // 3     # (e, 2): the face traversing it as given, and the other
        self.corners = np.unique(self.faces)        # the vertices its triangles use
        # The lowest and highest index as one triangle: uv checked against all of them.
        self._extremes = self.corners[[0, -1, -1]][None]

    def box(self, uv: np.ndarray, *, width: int, height: int
            ) -> tuple[int, int, int, int] | None:
        """``covered_box(uv, self.faces, ...)``, from the vertices the triangles use
        instead of every triangle's corners (the same extremes)."""
        uv = self._checked(uv, width, height)
        used = uv if self.corners.size == uv.shape[0] else uv[self.corners]
        return _pixel_box(used[:, 0], used[:, 1], width, height)

    def _checked(self, uv, width, height) -> np.ndarray:
        """``uv`` as (n, 2) float64, checked as :func:`rasterize_silhouette` checks it
        against the triangles."""
        uv, _ = checked_projection(uv, self._extremes, width, height)
        check_finite_used(uv, self.corners)
        return uv

    def rasterize(self, uv: np.ndarray, *, width: int, height: int,
                  window: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """``rasterize_silhouette(uv, self.faces, closed=True, ...)``, from the outline.

        Parameters and result as for :func:`rasterize_silhouette`; every vertex must be
        in front of the camera (as ``closed`` asks).
        """
        uv, faces = self._checked(uv, width, height), self.faces
        window = checked_window(window, width, height)
        turn = signed_turn(uv, faces)
        y = uv[:, 1]
        if (turn == 0.0).any() or (np.floor(y) == y).any():
            front = faces[turn >= 0.0]
            return fill_runs(window, (run for _, *run in triangle_spans(uv, front, window)))
        return self._mask(uv, turn >= 0.0, window)

    def _mask(self, uv, front, window):
        """The window's pixels between the outline's crossings of each row.

        A pixel centre is covered where the front triangles over it, counted from 0 at
        the row's start, are more than 0: the outline edges entered at or before it
        outnumber those left before it (a pixel centre on an edge is inside).
        """
        wx0, wy0, wx1, wy1 = window
        first = front[self.sides[:, 0]]
        rim = first != front[self.sides[:, 1]]
        # Each outline edge as its front triangle traverses it: that triangle lies on its
        # left going down the image (y grows), on its right going up.
        tail, head = self.edges[rim].T
        tail, head = np.where(first[rim], tail, head), np.where(first[rim], head, tail)
        down = uv[head, 1] > uv[tail, 1]
        low, high = np.where(down, tail, head), np.where(down, head, tail)
        (xa, ya), (xb, yb) = uv[low].T, uv[high].T
        step = np.where(down, -1.0, 1.0)             # entering the surface: +1
        # Evaluated like every triangle's edges: from the lower end, the same operands.
        slope = np.divide(xb - xa, yb - ya, out=np.zeros_like(xa), where=yb > ya)
        # Clipped before the integer cast, as far off-screen rows would overflow int64.
        row0 = np.clip(np.ceil(ya), wy0, wy1).astype(np.int64)
        count = np.maximum(np.clip(np.floor(yb), wy0 - 1, wy1 - 1).astype(np.int64) - row0 + 1,
                           0)
        edge = np.repeat(np.arange(count.size), count)
        rows = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count - row0, count)
        x = xa[edge] + (rows.astype(np.float64) - ya[edge]) * slope[edge]
        step = step[edge]
        # An entry counts from the first pixel centre at or after it, an exit from the
        # first one after it; one column past the window takes what ends beyond it.
        column = np.clip(np.where(step > 0.0, np.ceil(x), np.floor(x) + 1.0), wx0, wx1)
        width, height = wx1 - wx0 + 1, wy1 - wy0
        change = np.bincount((rows - wy0) * width + column.astype(np.int64) - wx0,
                             weights=step, minlength=height * width)
        return np.cumsum(change.reshape(height, width), axis=1)[:, :-1] > 0.0


def covered_box(uv: np.ndarray, faces: np.ndarray, *, width: int, height: int
                ) -> tuple[int, int, int, int] | None:
    """The box of the image's pixels whose centres the triangles can cover.

    Parameters
    ----------
    uv : (n, 2) float64, pixels
    faces : (f, 3) int
    width, height : int
        Image size in pixels.

    Returns
    -------
    (x0, y0, x1, y1) int or None
        Half-open pixel ranges ``[x0, x1) x [y0, y1)`` inside the image holding every
        pixel :func:`rasterize_silhouette` can set; None when it can set none.

    Raises
    ------
    ValueError
        As :func:`rasterize_silhouette`.
    """
    uv, faces = checked_projection(uv, faces, width, height)
    check_finite_used(uv, faces)
    if not faces.size:
        return None
    return _pixel_box(*(np.ascontiguousarray(uv[:, k])[faces] for k in range(2)), width, height)


def _pixel_box(x: np.ndarray, y: np.ndarray, width: int, height: int
               ) -> tuple[int, int, int, int] | None:
    """The box of the image's pixel centres between the extremes of ``x`` and ``y``
    (non-empty float arrays, pixels), as :func:`covered_box` returns it."""
    box = []
    for z, size in ((x, width), (y, height)):
        box.append((max(np.ceil(z.min()), 0.0), min(np.floor(z.max()) + 1.0, size)))
    (x0, x1), (y0, y1) = box
    if x0 >= x1 or y0 >= y1:
        return None
    return int(x0), int(y0), int(x1), int(y1)


def render_shaded(uv: np.ndarray, depth: np.ndarray, normals: np.ndarray | None,
                  faces: np.ndarray, *, width: int, height: int,
                  background: np.ndarray | None = None,
                  light_dir=(0.0, 0.0, -1.0), color=(220, 190, 170)) -> np.ndarray:
    """Flat-shaded image by the painter's algorithm (far triangles first, near on top).

    For making synthetic captures: a pixel is covered exactly when
    :func:`rasterize_silhouette` sets it, and takes the colour of the nearest covering
    triangle by mean vertex depth. Triangles with a vertex at depth <= 0 are skipped.

    Parameters
    ----------
    uv : (n, 2) float64, pixels
        Projected vertex positions.
    depth : (n,) float64, scene units
        Camera-space z of the vertices.
    normals : (f, 3) float64 or None
        Per-face normals in the frame of ``light_dir`` (any length); None renders every
        face in full ``color``.
    faces : (f, 3) int
        Vertex indices of each triangle.
    width, height : int
        Image size in pixels.
    background : (height, width, 3) uint8, optional
        Image to draw over; mid grey if None.
    light_dir : (3,) float64
        Direction towards the light. The default, -z, is a headlight for camera-space
        normals.
    color : (3,) int
        Colour of a face facing the light, 0..255.

    Returns
    -------
    (height, width, 3) uint8
        Two-sided Lambert shading: ``color * (a + (1 - a) |n . l|)`` with ``a = 0.25``.
    """
    uv, faces = checked_projection(uv, faces, width, height)
    depth = np.asarray(depth, dtype=np.float64)
    if depth.shape != (uv.shape[0],):
        raise ValueError(f"depth must be ({uv.shape[0]},), got {depth.shape}")
    if background is None:
        image = np.full((height, width, 3), 128, dtype=np.uint8)
    else:
        image = np.array(background, dtype=np.uint8)
        if image.shape != (height, width, 3):
            raise ValueError(f"background must be ({height}, {width}, 3), "
                             f"got {image.shape}")
    if normals is None:
        shade = np.ones(faces.shape[0])
    else:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.shape != faces.shape:
            raise ValueError(f"normals must be {faces.shape}, got {normals.shape}")
        light = np.asarray(light_dir, dtype=np.float64)
        if light.shape != (3,) or not np.linalg.norm(light) > 0.0:
            raise ValueError(f"light_dir must be a non-zero (3,) vector, got {light_dir!r}")
        lengths = np.linalg.norm(normals, axis=1)
        cosine = np.abs(normals @ light) / (np.where(lengths > 0, lengths, np.inf)
                                           * np.linalg.norm(light))
        shade = _AMBIENT + (1.0 - _AMBIENT) * cosine
    face_color = np.round(np.asarray(color, dtype=np.float64) * shade[:, None])
    face_color = np.clip(face_color, 0, 255).astype(np.uint8)

    corner_depth = depth[faces]
    visible = np.flatnonzero((corner_depth > 0.0).all(axis=1))
    order = visible[np.argsort(-corner_depth[visible].mean(axis=1), kind="stable")]
    check_finite_used(uv, faces[order])
    # owner[pixel] = rank in far-to-near order of the nearest covering triangle.
    owner = np.full(height * width, -1, dtype=np.int64)
    for tri, start, length in triangle_spans(uv, faces[order], (0, 0, width, height)):
        np.maximum.at(owner, run_pixels(start, length), np.repeat(tri, length))
    covered = owner >= 0
    image.reshape(-1, 3)[covered] = face_color[order[owner[covered]]]
    return image


def rasterize_depth(uv: np.ndarray, depth: np.ndarray, faces: np.ndarray, *, width: int,
                    height: int) -> np.ndarray:
    """Depth buffer: at each pixel centre, the camera-space z of the nearest triangle.

    Of a mesh in front of the camera, covers exactly the pixels
    :func:`rasterize_silhouette` sets. Depth is interpolated
    perspective-correctly (``1 / z`` is linear in the image). Triangles with a vertex at
    depth <= 0 are skipped.

    Parameters
    ----------
    uv : (n, 2) float64, pixels
        Projected vertex positions.
    depth : (n,) float64, scene units
        Camera-space z of the vertices.
    faces : (f, 3) int
        Vertex indices of each triangle; winding does not matter.
    width, height : int
        Image size in pixels.

    Returns
    -------
    (height, width) float64, scene units
        Depth of the nearest surface at each pixel centre; ``inf`` where none.
    """
    uv, faces = checked_projection(uv, faces, width, height)
    depth = np.asarray(depth, dtype=np.float64)
    if depth.shape != (uv.shape[0],):
        raise ValueError(f"depth must be ({uv.shape[0]},), got {depth.shape}")
    faces = faces[(depth[faces] > 0.0).all(axis=1)]
    check_finite_used(uv, faces)
    # Per triangle, 1/z = gx x + gy y + g0 over the image (Cramer's rule on its corners).
    (xa, ya), (xb, yb), (xc, yc) = (uv[faces[:, k]].T for k in range(3))
    wa, wb, wc = (1.0 / depth[faces[:, k]] for k in range(3))
    det = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
    det = np.where(det == 0.0, np.inf, det)        # degenerate: no pixel centre inside
    gx = ((wb - wa) * (yc - ya) - (wc - wa) * (yb - ya)) / det
    gy = ((xb - xa) * (wc - wa) - (xc - xa) * (wb - wa)) / det
    g0 = wa - gx * xa - gy * ya
    inverse = np.zeros(height * width)             # 1/z; 0 is infinitely far
    for tri, start, length in triangle_spans(uv, faces, (0, 0, width, height)):
        pixel = run_pixels(start, length)
        t = np.repeat(tri, length)
        w = gx[t] * (pixel % width) + gy[t] * (pixel // width) + g0[t]
        np.maximum.at(inverse, pixel, np.maximum(w, np.finfo(float).tiny))
    with np.errstate(divide="ignore"):
        return (1.0 / inverse).reshape(height, width)
