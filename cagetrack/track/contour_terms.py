"""Silhouette terms: the tracked surface's rim against the observed contours, every camera.

A point of the surface's rim in a camera (its normal across the viewing ray) projects
onto the outline of the surface's silhouette, so where the tracked surface fits, its rim
samples lie on the observed contour. The distance of a rim sample to the plane of its
contour point (:class:`cagetrack.track.contours.Contours`) is its silhouette error in
scene units, at its own depth, so the silhouette terms are point-to-plane terms like a
cloud's (:func:`cagetrack.track.system.plane_pull`), gated, weighted and scaled like
them, and no image is rendered while tracking.

Both directions, as for clouds: every rim sample outside the observed outline pulls to
its nearest contour pixel (the surface stays inside the outline; a rim sample inside it
may be a rim that the body hides from the camera, so it gets no pull), and every contour
pixel pulls its nearest rim sample (the surface reaches the outline everywhere, and a
limb the prediction left behind). Pairs whose image normals disagree are dropped: a rim
facing the other way belongs to another part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cagetrack.geom.curvature import max_principal_curvature
from cagetrack.geom.kdtree import KDTree
from cagetrack.geom.mesh import unique_edges
from cagetrack.track.contours import Contours, tiled
from cagetrack.track.correspondences import geman_mcclure
from cagetrack.track.nearest import NearestCache
from cagetrack.track.system import Pull, plane_pull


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
    to the outline, and the body swells.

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
        owner = KDTree(v[samples], fast=True).query(v)[1]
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
    uv = tiled(np.take(uv_all.reshape(-1, 2), rim, axis=0), view)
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
        near = KDTree(uv, fast=True).query(contours.tree.points)[1]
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
