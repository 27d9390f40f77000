"""Normals of a point cloud that has none: robust local plane fits."""

from __future__ import annotations

import numpy as np

from cagetrack.geom.kdtree import KDTree


def estimate_normals(points: np.ndarray, *, neighbours: int = 16,
                     passes: int = 2) -> np.ndarray:
    """Unit normals of a cloud's points from their nearest neighbours' planes, unoriented.

    Each point's plane is the weighted principal-component fit of its ``neighbours``
    nearest points (itself included); after the first fit, each neighbour is weighted by
    the Geman-McClure loss of its distance to the plane, at the scale of the points'
    median distance to their planes, so that a neighbour on another part (across a thin
    gap) or an outlier barely tilts it.

    Parameters
    ----------
    points : (p, 3) float array, scene units
    neighbours : int, keyword-only
        Points per fit, >= 3 (fewer when the cloud is smaller).
    passes : int, keyword-only
        Fits per point, >= 1 (1: plain principal components).

    Returns
    -------
    (p, 3) float64 unit normals; their sign is arbitrary.
    """
    if neighbours < 3 or passes < 1:
        raise ValueError(f"neighbours must be >= 3 and passes >= 1, got {neighbours}, "
                         f"{passes}")
    p = np.ascontiguousarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (p, 3), got {p.shape}")
    k = min(neighbours, len(p))
    if k < 3:
        raise ValueError(f"a plane needs at least 3 points, the cloud has {len(p)}")
    near = KDTree(p, fast=True).query(p, k=k)[1].reshape(len(p), k)
    local = p[near]                                                   # (p, k, 3)
    weight = np.ones(local.shape[:2])
    for _ in range(passes):
        w = weight / weight.sum(axis=1, keepdims=True)
        centre = np.einsum("pk,pkd->pd", w, local)
        offset = local - centre[:, None, :]
        cov = np.einsum("pk,pki,pkj->pij", w, offset, offset)
        normal = np.linalg.eigh(cov)[1][:, :, 0]                      # smallest
        distance = np.abs(np.einsum("pkd,pd->pk", offset, normal))
        # A millionth of the neighbourhoods' size where the points are exactly planar.
        scale = max(float(np.median(distance)), 1e-6 * float(np.median(np.abs(offset))))
        weight = 1.0 / np.square(1.0 + np.square(distance / scale))
    return normal / np.linalg.norm(normal, axis=1, keepdims=True)
