"""Build a coarse cage around a closed model mesh.

Savoye & Franco ask for a cage "topologically similar to the enclosed object": where the
body has a gap (between the legs, between an arm and the torso) the cage must have one
too, or the two sides share cage vertices and move together. Recipe:

1. Wrap the model in an offset surface with CGAL's alpha wrap (through MeshLab; closed,
   2-manifold and free of self-intersections by construction). The carving ball is small
   (radius 1 % of the bounding-box diagonal) and the offset half the clearance, so the
   wrap fills creases and contacts but follows the body into every gap wider than about
   the ball's diameter.
2. Simplify the wrap to the target vertex count with topology-preserving quadric edge
   collapse. Given the capture's frames, each vertex's quadric is weighted by how far its
   neighbourhood is from moving rigidly over the sequence: joints, and places where two
   limbs that move apart pass close by, keep more cage vertices; rigid segments fewer.
   A few weighting strengths are tried and the cage whose coordinates best span the
   frames is kept.
3. Fit: move the cage vertices, by a sequence of small linear programmes, the least (in
   L1) that puts every model vertex inside with the requested clearance, with linearized
   constraints that keep nearby, non-adjacent parts of the cage (vertex-face and
   edge-edge pairs) apart; a step that still makes the cage cross itself is halved for
   the vertices involved.

If the simplified wrap crosses itself or the fit cannot clear the model, the wrap is
redone with a larger ball, which bridges the narrowest gaps. The result is validated with
:func:`cagetrack.cage_check.check_cage` before it is returned.
"""

from __future__ import annotations

import logging

import numpy as np
import pymeshlab
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.spatial import cKDTree

from cagetrack.cage_check import (check_cage, closest_weights, self_intersecting_faces,
                                  signed_distance)
from cagetrack.errors import InputError
from cagetrack.mean_value import mean_value_coordinates
from cagetrack.metrics import subspace_projection

log = logging.getLogger(__name__)

# Alpha-wrap ball sizes tried in turn, fractions of the bounding-box diagonal. The smallest
# keeps limbs apart (crane's legs are 5 cm, 2.3 %, apart just below the crotch); the larger
# ones bridge narrow gaps that a cage of the requested size cannot pass through.
_ALPHAS = (0.01, 0.02, 0.03)
# Wrap offset, fraction of the clearance: a tight wrap keeps gaps open; the fit adds the
# rest where the coarse cage cuts inside.
_OFFSET = 0.5
# Default clearance, fraction of the bounding-box diagonal.
_CLEARANCE = 0.005
# Motion weights: RMS rigid-fit residual of the _NEIGHBOURS template vertices nearest to
# each of about _SAMPLES sample vertices, over at most _FRAMES evenly spaced frames.
_NEIGHBOURS = 48
_SAMPLES = 1500
_FRAMES = 35
# Quadric weights (residual / median) ** exponent, one candidate cage per exponent: the
# simplification reacts to small weight changes unpredictably, and which strength is best
# differs from capture to capture, so the candidate whose span(H) (mean value
# coordinates of about _SCORE_POINTS template vertices) best fits those frames is kept.
_EXPONENTS = (0.25, 0.5, 0.75, 1.0)
_SCORE_POINTS = 2000
# Limb contacts: sample pairs closer than _CONTACT_NEAR of the diagonal in one frame and
# _CONTACT_APART times farther in another (crane: 0 in its first frame, up to 434 later).
_CONTACT_SAMPLES = 2500
_CONTACT_NEAR = 0.02
_CONTACT_APART = 4.0
# Fit: aim a little beyond the clearance so it ends in a few passes, not asymptotically.
_OVERSHOOT = 1.2
# Per pass each coordinate of a cage vertex moves at most this fraction of its shortest
# edge: small steps keep the linearization valid and fans from folding over.
_TRUST = 0.3
# Two nearby parts of the cage may approach each other down to this fraction of the
# clearance, and parts already closer may not approach further: they never touch.
_GAP_KEEP = 0.5
# Model vertices closer than the target plus this many clearances are constrained.
_BAND = 1.0
# L1 cost of a unit of unmet clearance against a unit of displacement: constraints first.
_SLACK_COST = 1e3
_MAX_PASSES = 30
_HALVINGS = 6
_VERTEX_TOLERANCE = 0.1


def build_cage(vertices: np.ndarray, faces: np.ndarray, *, target_vertices: int = 141,
               clearance: float | None = None,
               frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Generate a coarse, closed, outward-oriented cage strictly enclosing a model.

    Parameters
    ----------
    vertices : (m, 3) float array
        Model (template) vertex positions, e.g. metres.
    faces : (f, 3) int array
        Zero-based model triangles.
    target_vertices : int, keyword-only
        Wanted cage vertex count; the result is within 10 %.
    clearance : float, keyword-only
        Smallest allowed distance from a model vertex to the cage surface, model units.
        Default: 0.5 % of the model's bounding-box diagonal.
    frames : (t, m, 3) float array, keyword-only
        The sequence the cage will animate, in correspondence with ``vertices`` (model
        units; at most 35 evenly spaced frames are used). When given, the cage spends its
        vertices where the motion is least rigid.

    Returns
    -------
    cage_vertices : (n, 3) float64 array
        Cage positions, model units.
    cage_faces : (k, 3) int64 array
        Zero-based triangles, counter-clockwise seen from outside.

    Raises
    ------
    ValueError
        On wrongly shaped arrays, out-of-range indices, non-finite positions, a too small
        ``target_vertices`` or a non-positive ``clearance``.
    RuntimeError
        If no valid cage with the requested size and clearance could be made.
    """
    vertices, faces, frames = _checked_inputs(vertices, faces, frames)
    if int(target_vertices) != target_vertices or target_vertices < 8:
        raise ValueError(f"target_vertices must be an integer >= 8, got {target_vertices!r}")
    target_vertices = int(target_vertices)
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    clearance = _CLEARANCE * diag if clearance is None else float(clearance)
    if not clearance > 0:
        raise ValueError(f"clearance must be positive, got {clearance!r}")
    # A rigid sequence has zero non-rigidity everywhere: the tiny floor makes its weights
    # uniform instead of 0 / 0.
    residual = None if frames is None else motion_nonrigidity(vertices, frames) + 1e-9 * diag

    failures = []
    for alpha in _ALPHAS:
        wrap_v, wrap_f = _wrap(vertices, faces, alpha * diag, _OFFSET * clearance)
        if frames is None:
            cage_v, cage_f = _decimate(wrap_v, wrap_f, target_vertices, None)
        else:
            cage_v, cage_f = _best_weighted_decimation(
                wrap_v, wrap_f, target_vertices, residual[cKDTree(vertices).query(wrap_v)[1]],
                vertices, frames)
        try:
            cage_v = _fit_clearance(cage_v, cage_f, vertices, clearance)
            report = check_cage(cage_v, cage_f, model_vertices=vertices)
        except InputError as exc:
            failures.append(f"alpha {alpha:g}: {exc.problem}")
        except RuntimeError as exc:
            failures.append(f"alpha {alpha:g}: {exc}")
        else:
            if abs(report["vertices"] - target_vertices) <= _VERTEX_TOLERANCE * target_vertices:
                return cage_v, cage_f
            failures.append(f"alpha {alpha:g}: {report['vertices']} vertices")
        if alpha != _ALPHAS[-1]:
            log.info("cage with wrap ball %g of the diagonal failed (%s); trying a larger "
                     "ball", alpha, failures[-1].partition(": ")[2])
    raise RuntimeError(f"could not build a valid {target_vertices}-vertex cage with clearance "
                       f"{clearance:.4g} ({'; '.join(failures)})")


def build_sequence_cage(template: np.ndarray, faces: np.ndarray, frames: np.ndarray, *,
                        target_vertices: int = 141, clearance: float | None = None,
                        motion: bool = True,
                        reference: str = "auto") -> tuple[np.ndarray, np.ndarray, int | None,
                                                          dict]:
    """A cage for a sequence: around the pose whose limbs touch least, weighed by the motion.

    Parameters
    ----------
    template : (m, 3) float array
        Template positions, model units.
    faces : (f, 3) int array
        Zero-based triangles of the template (and of every frame).
    frames : (t, m, 3) float array
        Frames in correspondence with the template, model units: those of
        :func:`motion_frames` suffice.
    target_vertices, clearance : keyword-only
        As :func:`build_cage`.
    motion : bool, keyword-only
        Weigh the simplification by the frames' non-rigidity (:func:`build_cage`'s
        ``frames``).
    reference : {"auto", "template"}, keyword-only
        Pose the cage is built around: the template, or the template or frame with the
        fewest :func:`limb_contacts` (the template wins ties).

    Returns
    -------
    cage_vertices : (n, 3) float64, model units, in the reference pose
    cage_faces : (k, 3) int64
    reference_index : int or None
        Index into ``frames`` of the reference pose; None for the template.
    contacts : dict
        ``limb_contacts_template`` and ``limb_contacts_reference`` (empty without auto).
    """
    if reference not in ("auto", "template"):
        raise ValueError(f"reference must be 'auto' or 'template', got {reference!r}")
    template = np.asarray(template, dtype=np.float64)
    frames = np.asarray(frames, dtype=np.float64)
    index, model, contacts = None, template, {}
    if reference == "auto":
        counts = limb_contacts(np.concatenate([template[None], frames]))
        best = int(np.argmin(counts))
        contacts = {"limb_contacts_template": int(counts[0]),
                    "limb_contacts_reference": int(counts[best])}
        if best > 0:
            index, model = best - 1, frames[best - 1]
    cage_v, cage_f = build_cage(model, faces, target_vertices=target_vertices,
                                clearance=clearance, frames=frames if motion else None)
    return cage_v, cage_f, index, contacts


def _checked_inputs(vertices, faces, frames):
    """The inputs as float64 / int64 arrays, or ValueError naming the actual shape."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] < 4:
        raise ValueError(f"vertices must be (m >= 4, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] < 4:
        raise ValueError(f"faces must be (f >= 4, 3), got {faces.shape}")
    if faces.min() < 0 or faces.max() >= vertices.shape[0]:
        raise ValueError(f"faces index vertices outside 0..{vertices.shape[0] - 1}")
    if not np.isfinite(vertices).all():
        raise ValueError("vertices have NaN or infinite coordinates")
    if frames is None:
        return vertices, faces, None
    frames = np.asarray(frames, dtype=np.float64)
    if frames.ndim != 3 or frames.shape[0] < 1 or frames.shape[1:] != vertices.shape:
        raise ValueError(f"frames must be (t >= 1, {vertices.shape[0]}, 3), got {frames.shape}")
    if not np.isfinite(frames).all():
        raise ValueError("frames have NaN or infinite coordinates")
    return vertices, faces, frames


def motion_nonrigidity(vertices: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """How far the neighbourhood of each template vertex is from moving rigidly.

    For about 1500 evenly spread sample vertices, the 48 template vertices nearest in
    space (so a neighbourhood at the crotch holds both legs) are fitted by the best
    rotation and translation (Kabsch) in each of at most 35 evenly spaced frames; the
    residual is averaged (RMS) over neighbours and frames. Every vertex takes the value
    of its nearest sample.

    Parameters
    ----------
    vertices : (m, 3) float64 array
        Template positions, model units.
    frames : (t, m, 3) float64 array
        The sequence, in correspondence with ``vertices``.

    Returns
    -------
    (m,) float64 array
        RMS rigid-fit residual, model units; 0 where the motion is rigid.
    """
    m = vertices.shape[0]
    picks = motion_frames(frames.shape[0])
    samples = np.arange(0, m, max(1, m // _SAMPLES))
    k = min(_NEIGHBOURS, m)
    _, hood = cKDTree(vertices).query(vertices[samples], k=k)            # (s, k)
    rest = vertices[hood] - vertices[hood].mean(axis=1, keepdims=True)   # (s, k, 3)
    moved = frames[picks][:, hood]                                       # (t, s, k, 3)
    moved -= moved.mean(axis=2, keepdims=True)
    cov = np.einsum("ski,tskj->tsij", rest, moved)
    singular = np.linalg.svd(cov, compute_uv=False)
    singular[..., 2] *= np.sign(np.linalg.det(cov))  # a rotation, never a reflection
    squared = ((rest**2).sum(axis=(1, 2)) + (moved**2).sum(axis=(2, 3))
               - 2.0 * singular.sum(axis=2))                             # (t, s)
    residual = np.sqrt(np.maximum(squared, 0.0).mean(axis=0) / k)
    _, nearest = cKDTree(vertices[samples]).query(vertices)
    return residual[nearest]


def limb_contacts(frames: np.ndarray) -> np.ndarray:
    """How many places of the body touch in each frame, though they move apart elsewhere.

    Pairs of about 2500 evenly spread vertices closer than 2 % of the bounding-box
    diagonal (the median over the frames) in a frame, and more than 8 % apart in another
    frame of the sequence, are counted: an arm resting on the torso, the legs together. A
    cage built around a frame without such contacts keeps the limbs apart (a cage around
    touching limbs must join them, and then moves them together).

    Parameters
    ----------
    frames : (t, m, 3) float array
        Frames in correspondence, model units (e.g. the template and some frames).

    Returns
    -------
    (t,) int64: the number of touching pairs in each frame.
    """
    frames = np.asarray(frames, dtype=np.float64)
    points = frames[:, ::max(1, frames.shape[1] // _CONTACT_SAMPLES)]
    near = _CONTACT_NEAR * float(np.median(np.linalg.norm(np.ptp(frames, axis=1), axis=1)))
    counts = np.zeros(frames.shape[0], dtype=np.int64)
    for k, frame in enumerate(points):    # one cKDTree per frame; the pairs are vectorized
        pairs = cKDTree(frame).query_pairs(near, output_type="ndarray")
        apart = np.linalg.norm(points[:, pairs[:, 0]] - points[:, pairs[:, 1]], axis=2)
        counts[k] = int((apart.max(axis=0) > _CONTACT_APART * near).sum())
    return counts


def motion_frames(count: int) -> np.ndarray:
    """Which frames of a ``count``-frame sequence :func:`build_cage` looks at.

    Returns (p,) int64 indices into the sequence, increasing: at most 35, evenly spaced,
    first and last included. A caller reading frames from disk needs only these.
    """
    return np.unique(np.linspace(0, count - 1, min(count, _FRAMES)).round().astype(np.int64))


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
    template vertices and frames. Candidates that cross themselves (on crane, one of the
    four) cannot be fitted and are passed over, unless all do; then the caller's fit
    fails and tries a larger wrap ball. Returns (n, 3) float64 positions, (k, 3) int64
    faces.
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


def _unit_face_normals(cage_v, cage_f):
    """Outward unit normals of the cage faces, (k, 3)."""
    tri = cage_v[cage_f]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _shortest_edges(cage_v, cage_f):
    """Length of the shortest edge at each cage vertex, (n,)."""
    start, end = cage_f.ravel(), np.roll(cage_f, -1, axis=1).ravel()
    length = np.linalg.norm(cage_v[start] - cage_v[end], axis=1)
    shortest = np.full(cage_v.shape[0], np.inf)
    np.minimum.at(shortest, start, length)
    np.minimum.at(shortest, end, length)
    return shortest


def _remeasure(model, cage_v, cage_f, state, band):
    """Refresh, in place, the clearance of the model vertices that may be below ``band``.

    ``state`` is (bound, face, weights): per model vertex a lower bound of its signed
    clearance (+ inside; exact where just measured), its nearest cage face and the
    barycentric weights of the nearest point.
    """
    bound, face, weights = state
    check = np.flatnonzero(bound < band)
    bound[check], face[check], weights[check] = signed_distance(model[check], cage_v, cage_f)


def _enclosure_rows(n, cage_f, normals, clear, face, weights, target):
    """Linearized ``clearance after the step >= target`` for the given model vertices.

    Moving the corners of a model vertex's nearest face by d moves the nearest point by
    sum_i w_i d_i, which changes the clearance by n_f . sum_i w_i d_i. Returns the sparse
    (r, 3n) matrix A and (r,) vector b of ``A d >= b`` (d the flattened (n, 3) step of
    the n cage vertices).
    """
    rows = clear.size
    corners = cage_f[face]                                               # (r, 3)
    values = weights[:, :, None] * normals[face][:, None, :]             # (r, 3, 3)
    cols = 3 * corners[:, :, None] + np.arange(3)
    matrix = sp.csr_matrix((values.ravel(), (np.repeat(np.arange(rows), 9), cols.ravel())),
                           shape=(rows, 3 * n))
    return matrix, target - clear


def _vertex_face_contacts(cage_v, cage_f, radius):
    """Pairs of a cage vertex and a face it is not a corner of, closer than ``radius``.

    Returns (p, 4) int64 corners (the vertex, then the face's three), (p, 4) float64
    coefficients and (p, 3) float64 offsets ``sum_i coef_i x_i``, the vector from the
    face's nearest point to the vertex.
    """
    n, k = cage_v.shape[0], cage_f.shape[0]
    vertex, face = np.repeat(np.arange(n), k), np.tile(np.arange(k), n)
    apart = ~(cage_f[face] == vertex[:, None]).any(axis=1)
    vertex, face = vertex[apart], face[apart]
    a = cage_v[cage_f[face, 0]]
    v, w = closest_weights(cage_v[vertex] - a, cage_v[cage_f[face, 1]] - a,
                           cage_v[cage_f[face, 2]] - a)
    corners = np.concatenate([vertex[:, None], cage_f[face]], axis=1)
    coefs = np.stack([np.ones_like(v), v + w - 1.0, -v, -w], axis=1)
    return _near(corners, coefs, cage_v, radius)


def _edge_edge_contacts(cage_v, cage_f, radius):
    """Pairs of cage edges without a common vertex, closer than ``radius``.

    Closest points of two segments (Ericson, *Real-Time Collision Detection*, 5.1.9).
    Returns (p, 4) int64 corners (both ends of the first edge, then of the second),
    (p, 4) float64 coefficients and (p, 3) float64 offsets between the closest points.
    """
    edges = np.unique(np.sort(np.concatenate([cage_f[:, [0, 1]], cage_f[:, [1, 2]],
                                              cage_f[:, [2, 0]]]), axis=1), axis=0)
    # Segments closer than radius have midpoints closer than radius plus both half-lengths.
    reach = radius + np.linalg.norm(cage_v[edges[:, 0]] - cage_v[edges[:, 1]], axis=1).max()
    pairs = cKDTree(cage_v[edges].mean(axis=1)).query_pairs(reach, output_type="ndarray")
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]  # a fixed row order for the LP
    e1, e2 = edges[pairs[:, 0]], edges[pairs[:, 1]]
    apart = ~((e1[:, :, None] == e2[:, None, :]).any(axis=(1, 2)))
    e1, e2 = e1[apart], e2[apart]
    p1, p2 = cage_v[e1[:, 0]], cage_v[e2[:, 0]]
    d1, d2 = cage_v[e1[:, 1]] - p1, cage_v[e2[:, 1]] - p2
    r = p1 - p2
    a, e = np.einsum("pi,pi->p", d1, d1), np.einsum("pi,pi->p", d2, d2)
    b, c, f = (np.einsum("pi,pi->p", x, y) for x, y in ((d1, d2), (d1, r), (d2, r)))
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0, 1)
    corners = np.concatenate([e1, e2], axis=1)
    coefs = np.stack([1.0 - s, s, t - 1.0, -t], axis=1)
    return _near(corners, coefs, cage_v, radius)


def _near(corners, coefs, cage_v, radius):
    """The contacts whose offset ``sum_i coef_i x_i`` is shorter than ``radius`` (and > 0)."""
    offset = np.einsum("pi,pij->pj", coefs, cage_v[corners])
    gap = np.linalg.norm(offset, axis=1)
    keep = (gap < radius) & (gap > 0)
    return corners[keep], coefs[keep], offset[keep]


def _separation_rows(cage_v, cage_f, radius, floor):
    """Linearized ``gap after the step >= kept gap`` for nearby, non-adjacent cage parts.

    The contacts are vertex-face and edge-edge pairs closer than ``radius`` (together they
    are every way two triangles can come to cross). Moving the corners by d changes the
    gap, the length of the offset between the two nearest points, by
    u . sum_i coef_i d_i with u the unit offset. After the step the gap must be at least
    ``min(gap, _GAP_KEEP * floor)``. Returns sparse (p, 3n) A and (p,) b of ``A d >= b``.
    """
    n = cage_v.shape[0]
    corners, coefs, offset = (np.concatenate(parts) for parts in zip(
        _vertex_face_contacts(cage_v, cage_f, radius),
        _edge_edge_contacts(cage_v, cage_f, radius)))
    gap = np.linalg.norm(offset, axis=1)
    values = coefs[:, :, None] * (offset / gap[:, None])[:, None, :]     # (p, 4, 3)
    cols = 3 * corners[:, :, None] + np.arange(3)
    matrix = sp.csr_matrix((values.ravel(), (np.repeat(np.arange(gap.size), 12),
                                             cols.ravel())), shape=(gap.size, 3 * n))
    return matrix, np.minimum(gap, _GAP_KEEP * floor) - gap


def _lp_step(cage_v, cage_f, clear, face, weights, trust, target, clearance):
    """The least L1 step (n, 3), each coordinate within ``trust``, meeting the constraints.

    Unmeetable clearance rows are relaxed with slack at a high cost, so the programme is
    always feasible (the zero step meets every separation row) and still makes progress.
    """
    n = cage_v.shape[0]
    enc_a, enc_b = _enclosure_rows(n, cage_f, _unit_face_normals(cage_v, cage_f), clear,
                                   face, weights, target)
    sep_a, sep_b = _separation_rows(cage_v, cage_f, 2.0 * np.sqrt(3.0) * trust.max(),
                                    clearance)
    rows, pairs = enc_b.size, sep_b.size
    eye = sp.identity(3 * n, format="csr")
    # Variables: step d (3n), its magnitude e >= |d| (3n), slack s (rows); "A x <= b" form.
    a_ub = sp.vstack([
        sp.hstack([-enc_a, sp.csr_matrix((rows, 3 * n)), -sp.identity(rows)]),
        sp.hstack([-sep_a, sp.csr_matrix((pairs, 3 * n + rows))]),
        sp.hstack([eye, -eye, sp.csr_matrix((3 * n, rows))]),
        sp.hstack([-eye, -eye, sp.csr_matrix((3 * n, rows))]),
    ], format="csc")
    b_ub = np.concatenate([-enc_b, -sep_b, np.zeros(6 * n)])
    cost = np.concatenate([np.zeros(3 * n), np.ones(3 * n), np.full(rows, _SLACK_COST)])
    limit = np.repeat(trust, 3)
    bounds = np.column_stack([np.concatenate([-limit, np.zeros(3 * n + rows)]),
                              np.concatenate([limit, np.full(3 * n + rows, np.inf)])])
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if result.status != 0:
        raise RuntimeError(f"cage fit: linear programme failed ({result.message})")
    return result.x[:3 * n].reshape(n, 3)


def _guarded(cage_v, cage_f, step):
    """The step, halved for the vertices of faces it makes cross (finally dropped there).

    Returns the (n, 3) safe step and an (n,) bool mask of the vertices it was cut for.
    """
    step = step.copy()
    cut = np.zeros(cage_v.shape[0], dtype=bool)
    for _ in range(_HALVINGS):
        crossing = self_intersecting_faces(cage_v + step, cage_f)
        if not crossing.any():
            return step, cut
        hit = np.unique(cage_f[crossing])
        step[hit] *= 0.5
        cut[hit] = True
    step[hit] = 0.0
    if self_intersecting_faces(cage_v + step, cage_f).any():
        return np.zeros_like(step), np.ones_like(cut)
    return step, cut


def _fit_clearance(cage_v, cage_f, model, clearance):
    """Move cage vertices until every model vertex is inside with the clearance.

    Returns
    -------
    (n, 3) float64 array
        Moved cage vertices (faces unchanged).

    Raises
    ------
    RuntimeError
        If the simplified cage crosses itself, or the fit stops moving or runs out of
        passes before all model vertices clear.
    """
    if self_intersecting_faces(cage_v, cage_f).any():
        raise RuntimeError("the simplified wrap crosses itself")
    cage_v = cage_v.copy()
    trust = _TRUST * _shortest_edges(cage_v, cage_f)
    target = _OVERSHOOT * clearance
    # Model vertices within this band get a constraint (and an exact measurement). One
    # far outside it may still be pushed below the clearance by a long step; its bound
    # then drops into the band and the next pass takes care of it. The loop ends only when
    # every bound, a true lower bound, clears, so the band only trades passes for time.
    band = target + _BAND * clearance
    state = (np.full(model.shape[0], -np.inf), np.zeros(model.shape[0], dtype=np.int64),
             np.zeros((model.shape[0], 3)))
    closest = -np.inf
    for _ in range(_MAX_PASSES):
        _remeasure(model, cage_v, cage_f, state, band)
        bound, face, weights = state
        if bound.min() >= clearance:
            return cage_v
        if bound.min() <= closest:
            # No progress since the best pass: the linearization flips between nearby
            # faces (a 2-cycle in a swung pose). Smaller steps where it is still too close.
            trust[np.unique(cage_f[face[bound < clearance]])] *= 0.5
        closest = max(closest, float(bound.min()))
        rows = np.flatnonzero(bound < band)
        step, cut = _guarded(cage_v, cage_f, _lp_step(cage_v, cage_f, bound[rows], face[rows],
                                                      weights[rows], trust, target, clearance))
        # Where the plan had to be cut, plan smaller steps from now on, so the next
        # programme routes the clearance through other vertices instead of repeating it.
        trust[cut] *= 0.5
        moved = float(np.linalg.norm(step, axis=1).max())
        if moved <= 1e-3 * clearance:
            raise RuntimeError(f"cage fit is stuck with {int((bound < clearance).sum())} model "
                               f"vertices closer than the clearance (closest {bound.min():.4g})")
        cage_v += step
        bound -= moved
    raise RuntimeError(f"cage fit did not clear all model vertices in {_MAX_PASSES} passes")
