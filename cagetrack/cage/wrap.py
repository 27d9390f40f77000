"""The coarse mesh a cage starts from: the model's alpha wrap, simplified to the wanted
vertex count by quadric edge collapse (through MeshLab), weighted by the motion when the
frames are given.
"""

from __future__ import annotations

import numpy as np
import pymeshlab

from cagetrack.cage.motion import motion_frames
from cagetrack.coords.mean_value import mean_value_coordinates
from cagetrack.coords.subspace import subspace_projection
from cagetrack.geom.distance import self_intersecting_faces
from cagetrack.geom.kdtree import KDTree

# Quadric weights (residual / median) ** exponent, one candidate cage per exponent: the
# simplification reacts to small weight changes unpredictably, and which strength is best
# differs from capture to capture, so the candidate whose span(H) (mean value
# coordinates of about _SCORE_POINTS template vertices) best fits those frames is kept.
_EXPONENTS = (0.25, 0.5, 0.75, 1.0)
_SCORE_POINTS = 2000


def coarse_cage(model, faces, alpha, offset, target, residual, vertices, frames):
    """The wrap of ``model`` (m, 3) with ball radius ``alpha`` and ``offset`` (model units),
    simplified to about ``target`` vertices: (n, 3) float64 positions, (k, 3) int64 faces.

    Without ``frames`` (None) plainly; with them (t, m, 3), by
    :func:`_best_weighted_decimation`, weighted by ``residual`` ((m,) positive, the
    non-rigidity at each of the template ``vertices`` (m, 3), carried to the wrap's
    nearest vertices; None without frames).
    """
    wrap_v, wrap_f = _wrap(model, faces, alpha, offset)
    if frames is None:
        return _decimate(wrap_v, wrap_f, target, None)
    return _best_weighted_decimation(
        wrap_v, wrap_f, target, residual[KDTree(vertices).query(wrap_v)[1]], vertices, frames)


def _subspace_rms(cage_v, cage_f, points, motion):
    """RMS distance of the frames from their least-squares fit in span(H), model units.

    ``H`` is the (s, n) mean value coordinates of the template ``points`` (s, 3) in the
    cage; ``motion`` (t, s, 3) the same points in the frames. Points need not be inside.
    """
    fitted = subspace_projection(mean_value_coordinates(points, cage_v, cage_f), motion)
    return float(np.sqrt(np.mean(np.sum((motion - fitted) ** 2, axis=2))))


def _best_weighted_decimation(wrap_v, wrap_f, target, residual, vertices, frames):
    """The motion-weighted simplification of the wrap that represents the frames best.

    ``residual`` (w,) is the non-rigidity at each wrap vertex (positive); one candidate
    per exponent in ``_EXPONENTS``, scored by :func:`_subspace_rms` on evenly spread
    template vertices and frames. Candidates that cross themselves cannot be fitted and
    are passed over, unless all do; then the caller's fit fails and tries a larger wrap
    ball. Returns (n, 3) float64 positions, (k, 3) int64 faces.
    """
    points = np.arange(0, vertices.shape[0], max(1, vertices.shape[0] // _SCORE_POINTS))
    motion = frames[motion_frames(frames.shape[0])][:, points]
    ratio = residual / np.median(residual)
    candidates = [_decimate(wrap_v, wrap_f, target, ratio ** exponent)
                  for exponent in _EXPONENTS]
    usable = [c for c in candidates if not self_intersecting_faces(*c).any()] or candidates
    scores = [_subspace_rms(cage_v, cage_f, vertices[points], motion)
              for cage_v, cage_f in usable]
    return usable[int(np.argmin(scores))]


def _wrap(vertices, faces, alpha, offset):
    """Alpha wrap of the model: (w, 3) float64 positions and (k, 3) int64 triangles."""
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertices, faces))
    ms.generate_alpha_wrap(alpha=pymeshlab.PureValue(alpha), offset=pymeshlab.PureValue(offset))
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))


def _decimate(vertices, faces, target, quality):
    """Quadric edge collapse of a closed mesh to about ``target`` vertices, same topology.

    ``quality`` ((w,) float array or None) scales each vertex's quadric error, so highly
    weighted vertices are collapsed last. Returns (n, 3) float64 positions and (k, 3)
    int64 outward-oriented triangles.
    """
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertices, faces, v_scalar_array=quality)
                if quality is not None else pymeshlab.Mesh(vertices, faces))
    # Every option is passed: MeshLab keeps a filter's last values, so an omitted one
    # (qualityweight in particular) would depend on whatever ran before in the process.
    # A closed triangle mesh has E = 3 F / 2, so its Euler characteristic V - F / 2 (which
    # a topology-preserving collapse keeps, whatever the genus and component count)
    # fixes the face count of a mesh of ``target`` vertices.
    euler = vertices.shape[0] - faces.shape[0] // 2
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=2 * (target - euler), targetperc=0.0, qualitythr=0.3,
        preserveboundary=False, boundaryweight=1.0, preservenormal=True,
        preservetopology=True, optimalplacement=True, planarquadric=True,
        planarweight=0.001, qualityweight=quality is not None, autoclean=True,
        selected=False)
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))

