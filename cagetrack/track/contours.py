"""Silhouette terms: the tracked surface's rim against the observed contours, every camera.

A point of the surface's rim in a camera (its normal across the viewing ray) projects
onto the outline of the surface's silhouette, so where the tracked surface fits, its rim
samples lie on the observed contour. A contour pixel ``q`` with outward image normal
``m`` spans, with the camera's centre, the plane ``P^T (m, -m·q)``: every 3-D point
projecting onto the contour's tangent line at ``q``. The distance of a rim sample to
that plane is its silhouette error in scene units, at its own depth, so the silhouette
terms are point-to-plane terms like a cloud's (:func:`cagetrack.track.system.plane_pull`),
gated, weighted and scaled like them, and no image is rendered while tracking.

Both directions, as for clouds: every rim sample outside the observed outline pulls to
its nearest contour pixel (the surface stays inside the outline; a rim sample inside it
may be a rim that the body hides from the camera, so it gets no pull), and every contour
pixel pulls its nearest rim sample (the surface reaches the outline everywhere, and a
limb the prediction left behind). Pairs whose image normals
disagree are dropped: a rim facing the other way belongs to another part.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from cagetrack.track.correspondences import geman_mcclure
from cagetrack.track.system import Pull, plane_pull


@dataclass(frozen=True)
class ContourView:
    """One camera's observed contour, on the pinhole image (distortion removed).

    Attributes
    ----------
    projection : (3, 4) float64
        The camera's ``K [R | t]``.
    center : (3,) float64, scene units
        Its optical centre.
    points : (c, 2) float64, pixels
        Contour points, on the silhouette's edge (half a pixel out of its border pixels).
    normals : (c, 2) float64
        Their outward unit normals in the image.
    tree : scipy.spatial.cKDTree
        Of ``points``.
    """

    projection: np.ndarray
    center: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    tree: cKDTree

    def project(self, x: np.ndarray) -> np.ndarray:
        """Pinhole projection of world points (m, 3) to pixels (m, 2)."""
        h = x @ self.projection[:, :3].T + self.projection[:, 3]
        return h[:, :2] / h[:, 2:]

    def planes(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The planes through the centre and the tangent lines at contour points.

        Parameters
        ----------
        index : (r,) int array
            Contour points.

        Returns
        -------
        normal : (r, 3) float64
            Unit normals, pointing to the outside of the silhouette.
        offset : (r,) float64, scene units
            ``normal · x + offset`` is a point's signed distance to its plane.
        """
        m, q = self.normals[index], self.points[index]
        line = np.column_stack([m, -np.einsum("ij,ij->i", m, q)])           # (r, 3)
        plane = line @ self.projection                                      # (r, 4)
        norm = np.linalg.norm(plane[:, :3], axis=1)
        return plane[:, :3] / norm[:, None], plane[:, 3] / norm


def contour_view(mask: np.ndarray, camera, *, spacing: float) -> ContourView | None:
    """The observed contour of a silhouette, every ``spacing`` pixels along it.

    Contour pixels on the image's border are dropped (the silhouette is cut there, not
    outlined). Holes' outlines (an arm against the body) are contours too.

    Parameters
    ----------
    mask : (height, width) bool
        The observed silhouette.
    camera : cagetrack.capture.cameras.Camera
    spacing : float
        Pixels between kept contour points, >= 1.

    Returns
    -------
    ContourView, or None if the silhouette has no contour inside the image.
    """
    pixels = mask.astype(np.uint8)
    chains, _ = cv2.findContours(pixels, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    step = max(1, int(round(spacing)))
    points, tangents = [], []
    for chain in chains:
        c = chain[:, 0, :].astype(np.float64)
        if len(c) < 3:
            continue
        # Central differences a few pixels apart along the closed chain: the tangent.
        k = min(max(2, step), (len(c) - 1) // 2 or 1)
        keep = np.arange(0, len(c), step)
        points.append(c[keep])
        tangents.append(np.roll(c, -k, axis=0)[keep] - np.roll(c, k, axis=0)[keep])
    if not points:
        return None
    p, t = np.concatenate(points), np.concatenate(tangents)
    h, w = mask.shape
    inner = (p[:, 0] > 0) & (p[:, 1] > 0) & (p[:, 0] < w - 1) & (p[:, 1] < h - 1)
    p, t = p[inner], t[inner]
    length = np.linalg.norm(t, axis=1)
    p, t = p[length > 0], t[length > 0] / length[length > 0, None]
    if not len(p):
        return None
    n = np.column_stack([t[:, 1], -t[:, 0]])
    # Outward: the side where the mask ends (a chain's direction differs for holes).
    ahead = _inside(mask, p + 1.5 * n)
    behind = _inside(mask, p - 1.5 * n)
    n[ahead & ~behind] *= -1.0
    p = p + 0.5 * n            # border pixels' centres are half a pixel inside the edge
    if camera.dist.any():
        p = cv2.undistortPoints(p[:, None, :], camera.K, camera.dist, P=camera.K)[:, 0, :]
    return ContourView(projection=camera.P, center=camera.center, points=p, normals=n,
                       tree=cKDTree(p))


def contour_views(masks: list[np.ndarray], cameras: list, *, reference: np.ndarray,
                  sample_spacing: float) -> list[ContourView]:
    """One frame's observed contours in every camera that sees one.

    Contour points are kept every half a sample spacing, measured in each camera at the
    median depth of ``reference`` (the template): about two contour points per rim
    sample, whatever the image size.

    Parameters
    ----------
    masks : list of (height, width) bool
        The observed silhouettes, one per camera.
    cameras : list of cagetrack.capture.cameras.Camera
    reference : (m, 3) float array, scene units
        Points at the subject's distance (the template's vertices).
    sample_spacing : float
        Spacing of the tracked samples, scene units.

    Returns
    -------
    list of ContourView (cameras whose silhouette has no contour inside the image are
    left out).
    """
    views = []
    for mask, camera in zip(masks, cameras):
        depth = float(np.median(camera.depth(reference)))
        view = contour_view(mask, camera,
                            spacing=0.5 * sample_spacing * camera.K[0, 0] / depth)
        if view is not None:
            views.append(view)
    return views


def _inside(mask: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Whether pixel positions (m, 2) fall in the mask (False outside the image)."""
    col, row = np.rint(uv[:, 0]).astype(np.intp), np.rint(uv[:, 1]).astype(np.intp)
    ok = (col >= 0) & (row >= 0) & (col < mask.shape[1]) & (row < mask.shape[0])
    out = np.zeros(len(uv), dtype=bool)
    out[ok] = mask[row[ok], col[ok]]
    return out


@dataclass(frozen=True)
class ContourMatches:
    """The silhouette terms of one iteration.

    Attributes
    ----------
    pull : Pull
    residual : float
        RMS distance of both directions' pairs to their planes, each truncated at the
        gate (a rim sample or contour point without a pair counts the gate), scene units.
    """

    pull: Pull
    residual: float


def match_contours(views: list[ContourView], points: np.ndarray, normals: np.ndarray, *,
                   gate: float, scale: float, rim_cosine: float, min_cosine: float,
                   weight: float) -> ContourMatches:
    """Two-way matches between the samples' rims and the observed contours.

    Parameters
    ----------
    views : list of ContourView
    points, normals : (s, 3) float arrays
        The tracked samples' positions (scene units) and unit normals.
    gate : float, keyword-only
        Pairs further from their plane than this are dropped, scene units.
    scale : float, keyword-only
        Geman-McClure scale of that distance, scene units.
    rim_cosine : float, keyword-only
        A sample is on a camera's rim when ``|normal · ray|`` is below this.
    min_cosine : float, keyword-only
        Pairs whose image normals make a larger angle are dropped.
    weight : float, keyword-only
        Total weight of the silhouette terms in units of one sample's plane term: each
        direction of each view shares ``weight * s / (2 views)``.

    Returns
    -------
    ContourMatches
    """
    s = points.shape[0]
    rows_sample, rows_normal, rows_offset, rows_weight, cut = [], [], [], [], []
    share = weight * s / (2.0 * max(len(views), 1))
    for view in views:
        ray = points - view.center
        cos = np.einsum("ij,ij->i", normals, ray) / np.linalg.norm(ray, axis=1)
        rim = np.flatnonzero(np.abs(cos) < rim_cosine)
        if not len(rim):
            cut.append(np.full(len(view.points), gate))
            continue
        uv = view.project(points[rim])
        # The rim's image normal: where its 3-D normal points on the image.
        step = view.project(points[rim] + 1e-3 * gate * normals[rim]) - uv
        m = step / np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-300)
        # Rim -> contour: each rim sample's nearest contour point; contour -> rim: each
        # contour point's nearest rim sample. Pairs as (index in rim, contour point).
        pairs = ((np.arange(len(rim)), view.tree.query(uv)[1]),
                 (cKDTree(uv).query(view.points)[1], np.arange(len(view.points))))
        for (at, contour), one_sided in zip(pairs, (True, False)):
            sample = rim[at]
            plane_n, plane_d = view.planes(contour)
            signed = np.einsum("ij,ij->i", plane_n, points[sample]) + plane_d
            ok = np.abs(signed) <= gate
            ok &= np.einsum("ij,ij->i", m[at], view.normals[contour]) >= min_cosine
            cut.append(np.where(ok, np.abs(signed), gate))
            if one_sided:
                # A rim sample inside the outline may be a rim the body hides (a leg's
                # inner side): only those outside it are certainly wrong.
                cut[-1][signed <= 0] = 0.0
                ok &= signed > 0
            rows_sample.append(sample[ok])
            rows_normal.append(plane_n[ok])
            rows_offset.append(-signed[ok])
            rows_weight.append(geman_mcclure(signed[ok], scale) * (share / len(at)))
    if rows_sample:
        pull = plane_pull(s, np.concatenate(rows_sample), np.concatenate(rows_normal),
                          np.concatenate(rows_offset), np.concatenate(rows_weight))
    else:
        pull = plane_pull(s, np.zeros(0, int), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    residual = float(np.sqrt(np.mean(np.square(np.concatenate(cut))))) if cut else gate
    return ContourMatches(pull=pull, residual=residual)
