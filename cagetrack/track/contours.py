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
limb the prediction left behind). Pairs whose image normals disagree are dropped: a rim
facing the other way belongs to another part.

All cameras are matched at once: each camera's pixels are moved to their own far-apart
tile of one plane, so one nearest-neighbour query per direction serves every camera and
no pair crosses cameras.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pykdtree.kdtree import KDTree

from cagetrack.geom.curvature import max_principal_curvature
from cagetrack.geom.mesh import unique_edges
from cagetrack.track.correspondences import geman_mcclure
from cagetrack.track.nearest import NearestCache
from cagetrack.track.system import Pull, plane_pull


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
    tree : pykdtree.kdtree.KDTree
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
                   tree=KDTree(_tiled(points, view)), spacing=float(spacing))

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
        # (8 cameras, 1500 samples: 0.17 ms for this method, against 0.40 ms with the
        # batched (s, 3) @ (v, 3, 3) products).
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


def _tiled(uv: np.ndarray, view: np.ndarray) -> np.ndarray:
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


@dataclass(frozen=True)
class RimInsets:
    """How far inside its outline a tracked sample near a rim projects, at the truth.

    A sample at angle ``a`` from its rim (``sin a = |normal · ray|``) on a part of radius
    of curvature ``r`` across the rim projects ``r (1 - cos a)`` inside the smooth
    surface's outline. The observed outline is the template mesh's, which runs through
    vertices up to half an edge from the smooth rim (angle ``a_e``), so the inset is
    ``r (cos a_e - cos a)`` where positive, and at most ``spacing sin a`` (a sample is
    within about a spacing of its rim, also where the surface is flat). Without it every
    contour point pulls its nearest sample, which sparse samples leave inside the rim, out
    to the outline, and the body swells (crane, frame 0 from its own silhouettes: the
    nearest samples 3.1 mm, a pixel, inside; +5.4 % volume in one frame).

    Attributes
    ----------
    radius : (s,) float64, scene units
        Each sample's radius of curvature across a rim: ``1 / k1``
        (:func:`cagetrack.geom.curvature.max_principal_curvature`), the rim being where a
        part turns fastest from the camera (around a limb, not along it), with ``k1`` the
        median over the template vertices nearest to the sample (a vertex's own estimate
        is noisy); infinite where the surface is flat or hollow there.
    edge_cos : (s,) float64
        ``cos a_e``, ``a_e = min(edge / (2 r), pi / 2)``, ``edge`` the template's median
        edge length.
    spacing : float
        The samples' spacing, scene units.
    """

    radius: np.ndarray
    edge_cos: np.ndarray
    spacing: float

    @classmethod
    def of_template(cls, vertices: np.ndarray, faces: np.ndarray, samples: np.ndarray,
                    spacing: float) -> "RimInsets":
        """For the samples (s,) int of a template (m, 3) with faces (f, 3), scene units."""
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        k1 = max_principal_curvature(v, faces)
        owner = KDTree(v[samples]).query(v)[1].astype(np.intp)
        order = np.argsort(owner, kind="stable")
        cells = np.split(k1[order], np.cumsum(np.bincount(owner, minlength=len(samples)))[:-1])
        curvature = np.array([np.median(cell) if len(cell) else 0.0 for cell in cells])
        radius = np.divide(1.0, curvature, out=np.full(len(samples), np.inf),
                           where=curvature > 0)
        edges = unique_edges(np.asarray(faces))
        edge = float(np.median(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)))
        return cls(radius=radius, edge_cos=np.cos(np.minimum(edge / (2.0 * radius), np.pi / 2)),
                   spacing=float(spacing))

    def inset(self, sample: np.ndarray, sin: np.ndarray) -> np.ndarray:
        """Insets (r,) of samples ``sample`` (r,) int at ``sin a`` (r,), scene units."""
        r = self.radius[sample]
        finite = np.isfinite(r)
        curved = np.where(finite, r, 0.0) * np.maximum(
            self.edge_cos[sample] - np.sqrt(1.0 - sin ** 2), 0.0)
        return np.minimum(np.where(finite, curved, np.inf), self.spacing * sin)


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


@dataclass(frozen=True)
class ContourMatches:
    """The silhouette terms of one iteration.

    Attributes
    ----------
    pull : Pull
    residual : float
        RMS distance of both directions' pairs to their planes, each truncated at the
        residual gate (a rim sample outside the outline or a contour point without a pair
        counts the gate; a rim sample inside it, zero), scene units.
    pairs : ContourPairs
        The pairs they come from.
    """

    pull: Pull
    residual: float
    pairs: "ContourPairs"


@dataclass(frozen=True)
class ContourPairs:
    """The pairs of one matching between the samples' rims and the observed contours
    (:func:`match_contours`): the silhouette terms at any positions of the samples.

    Attributes
    ----------
    sample : (r,) intp
        The tracked sample of each pair.
    plane : (r, 3) float64
        Unit normal of its contour point's plane.
    offset : (r,) float64, scene units
        The plane's offset plus the sample's inset: ``plane · x + offset`` is the pair's
        signed distance, positive outside the outline.
    forward : (r,) bool
        The rim -> contour pairs (the others are contour -> rim).
    agree : (r,) bool
        Whether the pair's image normals agree (the others only count in the residual).
    weight : (r,) float64
        Each pair's weight before the robust loss.
    unpaired : int
        Contour points without a rim sample in their camera.
    samples : int
        The number of tracked samples.
    """

    sample: np.ndarray
    plane: np.ndarray
    offset: np.ndarray
    forward: np.ndarray
    agree: np.ndarray
    weight: np.ndarray
    unpaired: int
    samples: int

    def terms(self, points: np.ndarray, *, gate: float, scale: float,
              residual_gate: float | None = None) -> ContourMatches:
        """The terms of these pairs with the samples at ``points`` (s, 3), scene units:
        gate, Geman-McClure scale and residual gate as :func:`match_contours`'s."""
        signed = np.einsum("ij,ij->i", self.plane, np.take(points, self.sample, axis=0)) \
            + self.offset
        distance = np.abs(signed)
        # A rim sample inside the outline may be a rim the body hides (a leg's inner side):
        # only those outside it are certainly wrong.
        hidden = self.forward & (signed <= 0)
        ok = self.agree & (distance <= gate) & ~hidden
        rgate = gate if residual_gate is None else residual_gate
        cut = np.where(self.agree & (distance <= rgate), distance, rgate)
        cut[hidden] = 0.0
        pull = plane_pull(self.samples, self.sample[ok], self.plane[ok], -signed[ok],
                          geman_mcclure(signed[ok], scale) * self.weight[ok])
        squares = float(np.dot(cut, cut)) + self.unpaired * rgate ** 2
        return ContourMatches(pull=pull, pairs=self, residual=float(
            np.sqrt(squares / (len(cut) + self.unpaired))))


def match_contours(contours: Contours, points: np.ndarray, normals: np.ndarray, *,
                   gate: float, scale: float, rim_cosine: float, min_cosine: float,
                   weight: float, insets: RimInsets | None = None,
                   nearest: NearestCache | None = None,
                   residual_gate: float | None = None) -> ContourMatches:
    """Two-way matches between the samples' rims and the observed contours.

    Parameters
    ----------
    contours : Contours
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
        direction of each camera shares ``weight * s / (2 cameras)``.
    insets : RimInsets or None, keyword-only
        Where the samples belong relative to the outline (None: on it): a rim sample is
        held that far inside, in both directions.
    nearest : NearestCache or None, keyword-only
        Of ``contours.tree``, one slot per camera and sample (``view * s + sample``): the
        rim -> contour neighbours, kept from earlier iterations where a sample barely
        moved (None: all found now).
    residual_gate : float or None, keyword-only
        The gate of the residual, scene units (None: ``gate``).

    Returns
    -------
    ContourMatches
    """
    s, views = points.shape[0], len(contours.projections)
    uv_all, direction, cos = contours.seen(points, normals)
    # Rim pairs as slots view * s + sample; np.take for the gathers, a quarter of the time
    # of fancy indexing.
    rim = np.flatnonzero(np.abs(cos) < rim_cosine)
    view, sample = np.divmod(rim, s)
    uv = _tiled(np.take(uv_all.reshape(-1, 2), rim, axis=0), view)
    x = np.take(points, sample, axis=0)
    inset = np.zeros(len(rim)) if insets is None else \
        insets.inset(sample, np.abs(np.take(cos, rim)))
    # The rim's image normal: where its 3-D normal points on the image.
    m = np.take(direction.reshape(-1, 2), rim, axis=0)
    m /= np.maximum(np.sqrt(np.einsum("ij,ij->i", m, m)), 1e-300)[:, None]
    share = weight * s / (2.0 * views)
    everyone = np.arange(len(contours.points))
    # Rim -> contour: each rim sample's nearest contour point in its camera; contour ->
    # rim: each contour point's nearest rim sample in its camera. As (rim pair, point).
    if nearest is None:
        nearest = NearestCache(contours.tree, views * s)
    at, contour = np.arange(len(rim)), nearest.query(rim, uv, x)
    forward = len(rim)                          # the first pairs are rim -> contour
    unpaired = len(everyone)                    # contour points without a rim sample
    if len(rim):
        # The contour tree keeps the tiled points, flat.
        near = KDTree(uv).query(contours.tree.data_pts.reshape(-1, 2))[1].astype(np.intp)
        same = np.take(view, near) == contours.view  # a camera without rim samples has none
        at = np.concatenate([at, near[same]])
        contour = np.concatenate([contour, everyone[same]])
        unpaired -= int(same.sum())
    # Both directions at once; each direction of each camera shares the same total weight.
    group = np.take(view, at)
    group[forward:] += views
    count = np.bincount(group, minlength=2 * views)
    agree = np.einsum("ij,ij->i", np.take(m, at, axis=0),
                      np.take(contours.normals, contour, axis=0)) >= min_cosine
    pairs = ContourPairs(
        sample=np.take(sample, at), plane=np.take(contours.plane_normals, contour, axis=0),
        offset=np.take(contours.plane_offsets, contour) + np.take(inset, at),
        forward=np.arange(len(at)) < forward, agree=agree,
        weight=share / np.maximum(np.take(count, group), 1), unpaired=unpaired, samples=s)
    return pairs.terms(points, gate=gate, scale=scale, residual_gate=residual_gate)
