"""What a frame's reconstruction says, checked against its silhouettes.

Two kinds of reconstruction reach the tracker: a *surface* (multi-view stereo, a laser
or depth scan, a mesh) lies on the body with noise, holes and outliers; a *visual hull*
(the silhouettes' cones intersected, by voxels or polyhedra) contains the body and
touches it only along the rims the cameras see, so each of its points lies on the cone
of some camera's silhouette, where a surface's points lie on those cones only near the
rims. Either way the silhouettes decide where the two disagree: points that project
outside a silhouette are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cagetrack.track.normals import estimate_normals

KINDS = ("surface", "visual_hull")

# A point further than this from every silhouette cone (fraction of the template's
# diagonal: several voxels of any usable hull) is off the hull.
_OFF_CONE = 0.01
# A visual hull has at most this share of its points off the cones (rounding of its
# voxels or polygons); a surface has many more wherever it turns away from every camera.
_HULL_SHARE = 0.02
# Points outside a silhouette by more than this many pixels are dropped.
_CARVE_TOLERANCE_PX = 2.0


@dataclass(frozen=True)
class KindDecision:
    """The reconstruction's kind and what it was decided from.

    Attributes
    ----------
    kind : {"surface", "visual_hull"}
    share_off_cones : float or None
        Share of the points examined that lie further than 1 % of the diagonal from
        every silhouette cone (None: not measured, the kind was set).
    points : int
        Points examined.
    """

    kind: str
    share_off_cones: float | None
    points: int

    def as_dict(self) -> dict:
        return {"kind": self.kind, "share_off_cones": self.share_off_cones,
                "points": self.points}


def cone_distance(points: np.ndarray, masks: list[np.ndarray], cameras: list) -> np.ndarray:
    """Each point's least distance to the edge of a silhouette, over the cameras, measured
    at the point's depth, (p,) float64, scene units (inf without a camera in front).

    Parameters
    ----------
    points : (p, 3) float array, scene units
    masks : list of (height, width) bool
        The frame's silhouettes.
    cameras : list of cagetrack.capture.cameras.Camera
    """
    points = np.asarray(points, dtype=np.float64)
    best = np.full(len(points), np.inf)
    for mask, camera in zip(masks, cameras):
        if not mask.any():
            continue
        m = mask.astype(np.uint8)
        # Pixel centres' distances to the nearest pixel on the other side, less half a
        # pixel: the distance to the silhouette's edge.
        edge = np.where(mask, cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE),
                        cv2.distanceTransform(1 - m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)) - 0.5
        depth = camera.depth(points)
        uv = np.rint(camera.project(points))
        h, w = mask.shape
        ok = (depth > 0) & np.isfinite(uv).all(axis=1)
        col = np.clip(np.where(ok, uv[:, 0], 0), 0, w - 1).astype(np.intp)
        row = np.clip(np.where(ok, uv[:, 1], 0), 0, h - 1).astype(np.intp)
        scene = edge[row, col] * np.where(ok, depth, np.inf) / camera.K[0, 0]
        best = np.minimum(best, np.where(ok, scene, np.inf))
    return best


def classify(samples: list[tuple[np.ndarray, list[np.ndarray]]], cameras: list, *,
             diagonal: float) -> KindDecision:
    """Whether reconstructions are visual hulls or surfaces, from a few frames.

    Parameters
    ----------
    samples : list of (points (p, 3), masks)
        Frames' reconstructions, scene units, with their silhouettes in every camera.
    cameras : list of cagetrack.capture.cameras.Camera
    diagonal : float
        The template's bounding-box diagonal, scene units.

    Returns
    -------
    KindDecision
        ``visual_hull`` when at most 2 % of the points are further than 1 % of the
        diagonal from every silhouette cone.
    """
    distances = np.concatenate([cone_distance(p, m, cameras) for p, m in samples])
    seen = distances[np.isfinite(distances)]
    if not seen.size:
        return KindDecision("surface", None, 0)
    share = float(np.mean(seen > _OFF_CONE * diagonal))
    return KindDecision("visual_hull" if share <= _HULL_SHARE else "surface", share,
                        int(seen.size))


def inside_silhouettes(points: np.ndarray, masks: list[np.ndarray], cameras: list, *,
                       tolerance: float = _CARVE_TOLERANCE_PX) -> np.ndarray:
    """Which points (p, 3) project within ``tolerance`` pixels of the silhouette in every
    camera that sees the subject (cameras with an empty mask do not count), (p,) bool."""
    points = np.asarray(points, dtype=np.float64)
    keep = np.ones(len(points), dtype=bool)
    radius = int(np.ceil(tolerance))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2)
    for mask, camera in zip(masks, cameras):
        if not mask.any():
            continue
        grown = cv2.dilate(mask.astype(np.uint8), kernel) > 0 if radius else mask
        uv = np.rint(camera.project(points))
        h, w = mask.shape
        ok = (camera.depth(points) > 0) & np.isfinite(uv).all(axis=1)
        ok &= (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] < w) & (uv[:, 1] < h)
        inside = np.zeros(len(points), dtype=bool)
        inside[ok] = grown[uv[ok, 1].astype(np.intp), uv[ok, 0].astype(np.intp)]
        keep &= inside
    return keep


def pixel_footprint(points: np.ndarray, cameras: list) -> float:
    """The median over the cameras of a pixel's size at the points' median depth, scene
    units (0 without cameras): how precisely silhouettes place anything."""
    sizes = [float(np.median(c.depth(points))) / c.K[0, 0] for c in cameras]
    return float(np.median(sizes)) if sizes else 0.0


def prepare_points(points: np.ndarray, normals: np.ndarray | None, *, kind: str,
                   masks: list[np.ndarray] | None = None, cameras: list = ()
                   ) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """A frame's reconstruction as the tracker matches it.

    Points outside a silhouette are dropped (when ``masks`` are given); missing normals
    are estimated (:func:`cagetrack.track.normals.estimate_normals`, unoriented).

    Parameters
    ----------
    points : (p, 3) float array, scene units
    normals : (p, 3) float array or None
    kind : {"surface", "visual_hull"}, keyword-only
    masks : list of (height, width) bool or None, keyword-only
    cameras : list of cagetrack.capture.cameras.Camera, keyword-only

    Returns
    -------
    points : (q, 3) float64
    normals : (q, 3) float64 or None
    oriented : bool
        Whether the normals are the file's (oriented) rather than estimated.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    points = np.asarray(points, dtype=np.float64)
    if masks is not None:
        keep = inside_silhouettes(points, masks, cameras)
        points = points[keep]
        normals = None if normals is None else np.asarray(normals)[keep]
    if normals is not None:
        return points, np.asarray(normals, dtype=np.float64), True
    if len(points) < 3:
        return points, None, False
    return points, estimate_normals(points), False
