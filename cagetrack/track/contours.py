"""The observed contours of a frame's silhouettes in every camera, for the silhouette
terms (:mod:`cagetrack.track.contour_terms`).

A contour pixel ``q`` with outward image normal ``m`` spans, with the camera's centre,
the plane ``P^T (m, -m·q)``: every 3-D point projecting onto the contour's tangent line
at ``q``. All cameras' contour points are kept in one k-d tree, each camera's pixels
moved to their own far-apart tile of one plane, so one nearest-neighbour query serves
every camera and no pair crosses cameras.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cagetrack.geom.kdtree import KDTree

# Each camera's pixels are moved this far from the previous camera's: much more than any
# image's size, so a nearest neighbour is always in the same camera.
_TILE = 1.0e7


@dataclass(frozen=True)
class Contours:
    """One frame's observed contours in every camera, on the pinhole images (distortion
    removed), with the plane of each contour point.

    Attributes
    ----------
    projections : (v, 3, 4) float64
        The cameras' ``K [R | t]``.
    centers : (v, 3) float64, scene units
        Their optical centres.
    points : (c, 2) float64, pixels
        Contour points, on the silhouette's edge (half a pixel out of its border pixels).
    normals : (c, 2) float64
        Their outward unit normals in the image.
    view : (c,) int64
        The camera of each contour point.
    plane_normals : (c, 3) float64
        Unit normals of the planes through each point's camera centre and its tangent
        line, pointing to the outside of the silhouette.
    plane_offsets : (c,) float64, scene units
        ``plane_normal · x + plane_offset`` is a point's signed distance to the plane.
    tree : cagetrack.geom.kdtree.KDTree
        Of ``points``, each camera's in its own tile.
    spacing : float, scene units
        Of the contour points along the outlines, at the subject's depth (0: unknown).
    """

    projections: np.ndarray
    centers: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    view: np.ndarray
    plane_normals: np.ndarray
    plane_offsets: np.ndarray
    tree: KDTree
    spacing: float = 0.0

    @classmethod
    def build(cls, outlines: list[tuple[np.ndarray, np.ndarray]], cameras: list, *,
              spacing: float = 0.0) -> "Contours":
        """From each camera's ``(points, normals)`` (:func:`outline`), outlined every
        ``spacing`` scene units at the subject's depth; cameras without contour points
        are left out."""
        seen = [k for k, (p, _) in enumerate(outlines) if len(p)]
        outlines, cameras = [outlines[k] for k in seen], [cameras[k] for k in seen]
        projections = np.stack([c.P for c in cameras])
        view = np.concatenate([np.full(len(p), k) for k, (p, _) in enumerate(outlines)])
        points = np.concatenate([p for p, _ in outlines])
        normals = np.concatenate([n for _, n in outlines])
        line = np.column_stack([normals, -np.einsum("ij,ij->i", normals, points)])
        plane = np.einsum("ci,cij->cj", line, projections[view])             # (c, 4)
        norm = np.linalg.norm(plane[:, :3], axis=1)
        return cls(projections=projections, centers=np.stack([c.center for c in cameras]),
                   points=points, normals=normals, view=view,
                   plane_normals=plane[:, :3] / norm[:, None], plane_offsets=plane[:, 3] / norm,
                   tree=KDTree(tiled(points, view), fast=True),
                   spacing=float(spacing))

    def seen(self, points: np.ndarray, normals: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points (s, 3) with unit normals (s, 3), scene units, in every camera at once.

        Returns
        -------
        uv : (v, s, 2) float64, pixels
            Pinhole projections.
        direction : (v, s, 2) float64
            Where each normal points on each image: the derivative of the projection
            along it (not normalized).
        cos : (v, s) float64
            Cosine of the normal and the viewing ray.
        """
        # Every camera's rows at once, coordinates first: two (3v × 3) @ (3 × s) products
        # (less than half the time of batched (s, 3) @ (v, 3, 3) products).
        v = len(self.projections)
        rows = self.projections.reshape(3 * v, 4)
        h = (rows[:, :3] @ points.T + rows[:, 3:]).reshape(v, 3, -1)          # (v, 3, s)
        dh = (rows[:, :3] @ normals.T).reshape(v, 3, -1)
        depth = h[:, 2:]
        uv = h[:, :2] / depth
        direction = (dh[:, :2] - uv * dh[:, 2:]) / depth
        uv, direction = (np.ascontiguousarray(r.transpose(0, 2, 1)) for r in (uv, direction))
        # n · (x - c) / |x - c| for every camera centre c, by matrix products.
        along = np.einsum("sd,sd->s", normals, points)[None] - self.centers @ normals.T
        dist2 = (np.einsum("sd,sd->s", points, points)[None] - 2.0 * self.centers @ points.T
                 + np.einsum("vd,vd->v", self.centers, self.centers)[:, None])
        return uv, direction, along / np.sqrt(dist2)


def tiled(uv: np.ndarray, view: np.ndarray) -> np.ndarray:
    """Pixels (r, 2) of cameras ``view`` (r,) moved to each camera's tile."""
    out = np.array(uv, dtype=np.float64)
    out[:, 0] += _TILE * view
    return out


def outline(mask: np.ndarray, camera, *, spacing: float) -> tuple[np.ndarray, np.ndarray]:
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
    points : (c, 2) float64, pixels
        On the pinhole image (the camera's distortion removed), half a pixel out of the
        silhouette's border pixels: on its edge. ``c`` may be 0.
    normals : (c, 2) float64
        Outward unit normals in the image.
    """
    chains, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    step = max(1, int(round(spacing)))
    points, tangents = [np.zeros((0, 2))], [np.zeros((0, 2))]
    for chain in chains:
        c = chain[:, 0, :].astype(np.float64)
        if len(c) < 3:
            continue
        # Central differences a few pixels apart along the closed chain: the tangent.
        k = min(max(2, step), (len(c) - 1) // 2 or 1)
        keep = np.arange(0, len(c), step)
        points.append(c[keep])
        tangents.append(np.roll(c, -k, axis=0)[keep] - np.roll(c, k, axis=0)[keep])
    p, t = np.concatenate(points), np.concatenate(tangents)
    h, w = mask.shape
    length = np.linalg.norm(t, axis=1)
    keep = (p[:, 0] > 0) & (p[:, 1] > 0) & (p[:, 0] < w - 1) & (p[:, 1] < h - 1) & (length > 0)
    p, t = p[keep], t[keep] / length[keep, None]
    n = np.column_stack([t[:, 1], -t[:, 0]])
    # Outward: the side where the mask ends (a chain's direction differs for holes).
    ahead = _inside(mask, p + 1.5 * n)
    behind = _inside(mask, p - 1.5 * n)
    n[ahead & ~behind] *= -1.0
    p = p + 0.5 * n            # border pixels' centres are half a pixel inside the edge
    if camera.dist.any() and len(p):
        # The normals too, through the tangents (a normal is not carried along like a
        # vector: the undistortion is not conformal): the undistorted ends of a short
        # step along the contour, turned back to the normal's side.
        t = np.column_stack([-n[:, 1], n[:, 0]])
        ends = np.concatenate([p, p - 0.5 * t, p + 0.5 * t])
        ends = cv2.undistortPoints(ends[:, None, :], camera.K, camera.dist,
                                   P=camera.K)[:, 0, :]
        p, along = ends[:len(p)], ends[2 * len(p):] - ends[len(p):2 * len(p)]
        n = np.column_stack([along[:, 1], -along[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
    return p, n


def contour_views(masks: list[np.ndarray], cameras: list, *, reference: np.ndarray,
                  sample_spacing: float) -> Contours | None:
    """One frame's observed contours in every camera.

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
    Contours, or None without cameras or contour points.
    """
    outlines, spacing = [], 0.5 * sample_spacing
    for mask, camera in zip(masks, cameras):
        depth = float(np.median(camera.depth(reference)))
        outlines.append(outline(mask, camera, spacing=spacing * camera.K[0, 0] / depth))
    if not outlines or not sum(len(p) for p, _ in outlines):
        return None
    return Contours.build(outlines, cameras, spacing=spacing)


def _inside(mask: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Whether pixel positions (m, 2) fall in the mask (False outside the image)."""
    col, row = np.rint(uv[:, 0]).astype(np.intp), np.rint(uv[:, 1]).astype(np.intp)
    ok = (col >= 0) & (row >= 0) & (col < mask.shape[1]) & (row < mask.shape[0])
    out = np.zeros(len(uv), dtype=bool)
    out[ok] = mask[row[ok], col[ok]]
    return out
