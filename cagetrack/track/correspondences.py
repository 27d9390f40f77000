"""Robust two-way correspondences between the tracked surface and a frame's point cloud.

Both directions matter: surface -> data (every tracked sample's nearest data point) keeps
the surface on the data, data -> surface (every data point's nearest sample) pulls the
surface over data it does not explain yet, such as a limb that moved further than the
prediction. Pairs are gated by distance and weighted by the Geman-McClure loss, whose
influence falls to zero far out, so the outliers of a reconstruction get no pull. Where
the cloud has normals, the data -> surface pairs are also gated by normal agreement (a
data point facing away from its nearest sample is on the other side of a thin part; with
unoriented normals, only the planes' angle counts). The surface -> data pair, the
sample's nearest point, is not: while the prediction lags, nearest points that face away
still pull the samples the right way.

A visual hull bounds the body from outside and touches it only along the rims: a cloud
on a hull (``Cloud.one_sided``) only pulls samples that stick out of it, inwards, by how
far they are beyond the hull's tangent plane at their pair's point (the sample's own
plane would see the hull's points around a convex part below it, and shrink the part).

The pairs of one sample all share its normal, so their point-to-plane terms sum to one
term towards their weighted mean offset along it: each sample ends with one plane term
and one point term, whatever the number of data points, and the least-squares system
keeps the samples' size. Only the surface -> data pair, whose data point is the
sample's nearest, gets a point-to-point term: the data points owned by a sample spread
over its Voronoi cell, whose centroid is off the sample wherever the samples' density
changes, and pulling samples to it would slide the surface within itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from cagetrack.geom.kdtree import KDTree
from cagetrack.track.system import Pull, plane_pull, point_pull


@dataclass(frozen=True)
class Cloud:
    """One frame's reconstruction, ready to be matched (:func:`match`).

    Made where the frame is read (:meth:`build`): its k-d tree is most of a frame's
    set-up, and it does not depend on the tracking. Points are float32, the precision of
    the tracked samples' positions and of most reconstructions' files.

    Attributes
    ----------
    tree : cagetrack.geom.kdtree.KDTree
        Of every point, float32 (surface -> data matches).
    points : (d, 3) float32, scene units
        The points matched data -> surface: a fixed random subsample, in the order of a
        k-d tree's leaves (queries in that order are near one another).
    normals : (d, 3) float64 or None
        Their unit normals, if known.
    oriented : bool
        Whether the normals point outwards (False: their sign is arbitrary).
    one_sided : bool
        The cloud lies on a visual hull: it only bounds the surface from outside.
    tree_normals : (p, 3) float64 or None
        The unit normals of every point of ``tree``, for a one-sided cloud with normals.
    margin : float
        How far a sample may be outside a one-sided cloud before it is pulled in: the
        cloud's own precision, scene units (0 for a two-sided cloud).
    """

    tree: KDTree
    points: np.ndarray
    normals: np.ndarray | None
    oriented: bool = True
    one_sided: bool = False
    tree_normals: np.ndarray | None = None
    margin: float = 0.0

    @classmethod
    def build(cls, points: np.ndarray, normals: np.ndarray | None = None, *,
              samples: int, seed: int = 0, oriented: bool = True,
              one_sided: bool = False, margin: float = 0.0) -> "Cloud":
        """From a reconstruction's points (p, 3), scene units, and unit normals (p, 3) or
        None, matching at most ``samples`` of them data -> surface (chosen with ``seed``);
        ``oriented``, ``one_sided`` and ``margin`` as the attributes."""
        points = np.ascontiguousarray(points, dtype=np.float32)
        pick = np.arange(len(points))
        if len(points) > samples:
            pick = np.random.default_rng(seed).choice(len(points), samples, replace=False)
        pick = pick[KDTree(points[pick]).leaf_order]
        normals = None if normals is None else np.asarray(normals, dtype=np.float64)
        return cls(tree=KDTree(points, float32=True), points=points[pick],
                   normals=None if normals is None else normals[pick], oriented=oriented,
                   one_sided=one_sided, tree_normals=normals if one_sided else None,
                   margin=float(margin) if one_sided else 0.0)


@dataclass(frozen=True)
class Matches:
    """Each tracked sample's pull, at position ``x`` with normal ``n``:
    ``plane_weight (n·(x - plane_target))² + a point_weight |x - point_target|²``.

    Attributes
    ----------
    plane_weight : (s,) float64, >= 0
        Summed robust weights of both directions' pairs (0: no data near the sample).
    plane_target : (s, 3) float64, scene units
        The sample moved along its normal by the pairs' weighted mean offset.
    point_weight : (s,) float64, >= 0
        Robust weight of the sample's surface -> data pair.
    point_target : (s, 3) float64, scene units
        Its data point.
    explained : float
        Fraction of the (sub-sampled) data points with a gated match: how much of the
        cloud the surface accounts for.
    residual : float
        RMS of the distances along the normal of both directions, each truncated at the
        residual gate (the two directions' mean squares averaged), scene units.
    """

    plane_weight: np.ndarray
    plane_target: np.ndarray
    point_weight: np.ndarray
    point_target: np.ndarray
    explained: float
    residual: float

    def pull(self, points: np.ndarray, normals: np.ndarray, *, point_weight: float) -> Pull:
        """The matches as data terms of the samples at ``points`` with ``normals``.

        Parameters
        ----------
        points, normals : (s, 3) float arrays
            The samples the matches were made for (scene units) and their unit normals.
        point_weight : float, keyword-only
            ``a`` >= 0: weight of the point-to-point terms against the point-to-plane ones.
        """
        s = points.shape[0]
        offset = np.einsum("ij,ij->i", normals, self.plane_target - points)
        return (plane_pull(s, None, normals, offset, self.plane_weight)
                + point_pull(points, self.point_target, point_weight * self.point_weight))


def geman_mcclure(distance: np.ndarray, scale: float) -> np.ndarray:
    """IRLS weights of the Geman-McClure loss, ``(1 + (r / scale)²)^-2``, in (0, 1]."""
    return 1.0 / np.square(1.0 + np.square(distance / scale))


def match(points: np.ndarray, normals: np.ndarray, cloud: Cloud, *, gate: float,
          scale: float, spacing: float, min_cosine: float, balance: float = 1.0,
          residual_gate: float | None = None) -> Matches:
    """Two-way nearest-point matches between the samples and the data.

    Distances are measured along the sample's normal (point-to-plane): the samples are
    sparser than the data, so a data point on the surface is up to half a sample spacing
    away from its nearest sample even when the surface fits, and a point-to-point gate
    or weight would reject or bias exactly those matches.

    Parameters
    ----------
    points, normals : (s, 3) float arrays
        The tracked samples' positions (scene units) and unit normals.
    cloud : Cloud
        The frame's reconstruction: each sample is matched to its nearest point of the
        whole cloud, and each point of its subsample to its nearest sample.
    gate : float, keyword-only
        Pairs further apart than this along the normal are dropped, scene units.
    scale : float, keyword-only
        Geman-McClure scale of the distance along the normal, scene units.
    spacing : float, keyword-only
        The samples' spacing: pairs further apart than ``gate + spacing`` are dropped.
    min_cosine : float, keyword-only
        Data -> surface pairs whose normals make a larger angle are dropped (ignored
        without normals).
    balance : float, keyword-only
        Weight of the data -> surface direction against the other; each direction's
        weights are normalized by its number of points, so 1 makes them equal.
    residual_gate : float or None, keyword-only
        The gate of the residual, scene units (None: ``gate``); pairs are found out to
        the larger of the two gates, and only the residual sees those beyond ``gate``.

    Returns
    -------
    Matches
    """
    data_points, data_normals = cloud.points, cloud.normals
    s, d = points.shape[0], data_points.shape[0]
    rgate = gate if residual_gate is None else residual_gate
    bound = max(gate, rgate) + spacing
    points32 = points.astype(np.float32)      # for the float32 trees (see Cloud)
    # Surface -> data.
    dist, near = cloud.tree.query(points32, distance_upper_bound=bound)
    found = np.isfinite(dist)
    near = np.where(found, near, 0)
    t_sd = np.take(cloud.tree.points, near, axis=0).astype(np.float64)
    offset = np.einsum("ij,ij->i", normals, t_sd - points)
    plane = np.abs(offset)
    if cloud.one_sided:
        hull = None if cloud.tree_normals is None else np.take(cloud.tree_normals, near, axis=0)
        offset = -_beyond(points, normals, t_sd, hull, cloud.margin)
        plane = np.abs(offset)
    ok = found & (dist <= gate + spacing) & (plane <= gate)
    if cloud.one_sided:
        ok &= offset < 0
    w_sd = np.where(ok, geman_mcclure(plane, scale), 0.0)
    # Data -> surface, summed per sample.
    dist2, owner = KDTree(points32, float32=True).query(data_points,
                                                       distance_upper_bound=bound)
    found2 = np.isfinite(dist2)
    owner = np.where(found2, owner, 0)
    # np.take: a quarter of the time of fancy indexing for these row gathers.
    n_owner = np.take(normals, owner, axis=0)
    x_owner = np.take(points, owner, axis=0)
    offset2 = np.einsum("ij,ij->i", n_owner, data_points - x_owner)
    if cloud.one_sided:
        offset2 = -_beyond(x_owner, n_owner, data_points, data_normals, cloud.margin)
    plane2 = np.abs(offset2)
    if data_normals is not None:
        cosine = np.einsum("ij,ij->i", n_owner, data_normals)
        found2 &= (cosine if cloud.oriented else np.abs(cosine)) >= min_cosine
    ok2 = found2 & (dist2 <= gate + spacing) & (plane2 <= gate)
    if cloud.one_sided:
        ok2 &= offset2 < 0
    w_ds = np.where(ok2, geman_mcclure(plane2, scale), 0.0) * (balance * s / d)
    weight = w_sd + np.bincount(owner, weights=w_ds, minlength=s)
    shift = np.divide(w_sd * offset + np.bincount(owner, weights=w_ds * offset2, minlength=s),
                      weight, out=np.zeros(s), where=weight > 0)
    # Truncated at the gate, so unexplained data and unmatched samples count fully.
    cut = [np.where(f & (p <= rgate) & (dd <= rgate + spacing), p, rgate)
           for f, p, dd in ((found, plane, dist), (found2, plane2, dist2))]
    residual = np.sqrt(0.5 * (np.mean(cut[0] ** 2) + np.mean(cut[1] ** 2)))
    # A hull's nearest point is no target along the surface: no point-to-point terms.
    return Matches(plane_weight=weight, plane_target=points + shift[:, None] * normals,
                   point_weight=np.zeros(s) if cloud.one_sided else w_sd, point_target=t_sd,
                   explained=float(ok2.mean()), residual=float(residual))


def _beyond(x: np.ndarray, nx: np.ndarray, p: np.ndarray, np_: np.ndarray | None,
            margin: float) -> np.ndarray:
    """How far samples ``x`` (r, 3) with normals ``nx`` are outside the planes through
    hull points ``p`` (r, 3) with unit normals ``np_`` (r, 3, turned to face as ``nx``;
    None: the samples' own planes), less ``margin``; zero where closer, (r,) scene
    units."""
    if np_ is None:
        return np.maximum(np.einsum("ij,ij->i", nx, x - p) - margin, 0.0)
    facing = np.sign(np.einsum("ij,ij->i", nx, np_))
    return np.maximum(facing * np.einsum("ij,ij->i", np_, x - p) - margin, 0.0)
