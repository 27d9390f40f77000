"""A frame's synthetic reconstruction, of one of the kinds studios have.

- ``points``: ideal, uniform on the true surface with its normals, a little noise and
  outliers spread in the bounding box (:func:`cagetrack.synth.points.point_cloud`);
- ``visual-hull``: points on the hull the silhouettes carve, no normals, no noise
  (:func:`cagetrack.synth.hull.hull_points`);
- ``stereo``: the true surface where two cameras see it, no normals, millimetres of
  noise and clustered outliers (:func:`cagetrack.synth.stereo.stereo_points`).
"""

from __future__ import annotations

import numpy as np

from cagetrack.capture.cameras import Camera
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.synth.hull import hull_points
from cagetrack.synth.points import PointCloudOptions, corrupt, outlier_count, point_cloud
from cagetrack.synth.stereo import stereo_points

KINDS = ("points", "visual-hull", "stereo")

# Each kind's noise and outliers unless given. Stereo: 0.0015 of the diagonal, 3 mm per
# coordinate on a 2 m one.
DEFAULTS = {"points": PointCloudOptions(),
            "visual-hull": PointCloudOptions(noise=0.0, outliers=0.0),
            "stereo": PointCloudOptions(noise=0.0015, outliers=0.01)}


def reconstruct(kind: str, vertices: np.ndarray, faces: np.ndarray, cameras: list[Camera],
                masks: list[np.ndarray], options: PointCloudOptions,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
    """One frame's reconstruction of the given kind.

    Parameters
    ----------
    kind : {"points", "visual-hull", "stereo"}
    vertices : (m, 3) float array, scene units
        The frame's true surface.
    faces : (f, 3) int array, outward-oriented
    cameras : list of Camera
    masks : list of (height, width) bool arrays
        The frame's silhouettes in ``cameras`` (what the visual hull carves).
    options : PointCloudOptions
        ``points`` in all, outliers included (fewer if the hull or the seen surface has
        fewer), ``noise``, ``outliers``, and ``voxels`` for the hull.
    rng : numpy.random.Generator

    Returns
    -------
    points : (p, 3) float64, scene units, shuffled
    normals : (p, 3) float64 unit normals for ``points``, None for the other kinds
    """
    if kind == "points":
        return point_cloud(vertices, faces, options, rng)[:2]
    v = np.asarray(vertices, dtype=np.float64)
    count = options.points - outlier_count(options)
    if kind == "visual-hull":
        surface, outward = hull_points(masks, cameras, (v.min(axis=0), v.max(axis=0)),
                                       voxels=options.voxels, count=count, rng=rng)
    elif kind == "stereo":
        surface, outward = stereo_points(v, faces, cameras, count, rng)
    else:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return corrupt(surface, outward, options, bbox_diagonal(v), rng)[0], None
