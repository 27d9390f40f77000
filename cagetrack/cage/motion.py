"""What the capture's motion says about where a cage needs vertices.

Per-vertex non-rigidity (how far each neighbourhood is from moving rigidly over the
sequence), limb contacts (places that touch in one frame and are far apart in another)
and parting pairs (vertices close in the cage's pose that move apart), measured on at
most 35 evenly spaced frames.
"""

from __future__ import annotations

import numpy as np

from cagetrack.capture.frames import evenly_spaced_indices
from cagetrack.geom.kdtree import KDTree
from cagetrack.geom.mesh import edge_lengths

# Motion weights: RMS rigid-fit residual of the _NEIGHBOURS template vertices nearest to
# each of about _SAMPLES sample vertices, over at most _FRAMES evenly spaced frames.
_NEIGHBOURS = 48
_SAMPLES = 1500
_FRAMES = 35
# Limb contacts: sample pairs closer than _CONTACT_NEAR of the diagonal in one frame and
# _CONTACT_APART times farther in another.
_CONTACT_SAMPLES = 2500
_CONTACT_NEAR = 0.02
_CONTACT_APART = 4.0
# Parting: two vertices part when some frame puts them this many times farther apart than
# the reference pose does; neighbours on one surface stretch less.
_PARTING_RATIO = 3.0


def checked_sequence(vertices, faces, frames):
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
    _, hood = KDTree(vertices).query(vertices[samples], k=k)            # (s, k)
    rest = vertices[hood] - vertices[hood].mean(axis=1, keepdims=True)   # (s, k, 3)
    moved = frames[picks][:, hood]                                       # (t, s, k, 3)
    moved -= moved.mean(axis=2, keepdims=True)
    cov = np.einsum("ski,tskj->tsij", rest, moved)
    singular = np.linalg.svd(cov, compute_uv=False)
    singular[..., 2] *= np.sign(np.linalg.det(cov))  # a rotation, never a reflection
    squared = ((rest**2).sum(axis=(1, 2)) + (moved**2).sum(axis=(2, 3))
               - 2.0 * singular.sum(axis=2))                             # (t, s)
    residual = np.sqrt(np.maximum(squared, 0.0).mean(axis=0) / k)
    _, nearest = KDTree(vertices[samples]).query(vertices)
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
    # One cKDTree per frame; the frames share most of their pairs, so whether a pair
    # moves apart is measured once for all (i * count + j keys, i < j).
    count = points.shape[1]
    keys = [pairs[:, 0] * count + pairs[:, 1]
            for pairs in (KDTree(frame).query_pairs(near) for frame in points)]
    union = np.unique(np.concatenate(keys))
    first, second = np.divmod(union, count)
    apart = edge_lengths(points, np.stack([first, second], axis=1)).max(axis=0)
    parts = apart > _CONTACT_APART * near
    return np.array([int(parts[np.searchsorted(union, k)].sum()) for k in keys],
                    dtype=np.int64)


def parting_pairs(vertices: np.ndarray, frames: np.ndarray,
                  radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of vertices that are close in the cage's pose and move apart in the sequence.

    Pairs closer than ``radius`` in ``vertices`` (the pose the cage is built around) part
    if a frame puts them more than 3 times as far apart: the two legs below the crotch, an
    arm and the torso. Such a pair is on two sides of a gap the cage must keep open, or
    the two sides share cage vertices and move together.

    Parameters
    ----------
    vertices : (m, 3) float64 array
        Reference positions, model units.
    frames : (t, m, 3) float64 array
        The sequence, in correspondence (at most 35 evenly spaced frames are used).
    radius : float
        Largest reference distance considered, model units.

    Returns
    -------
    pairs : (p, 2) int64 array
        Vertex indices, ``pairs[:, 0] < pairs[:, 1]``.
    gaps : (p,) float64 array
        Their distance in ``vertices``, model units.
    """
    pairs = KDTree(vertices).query_pairs(radius)       # (p, 2)
    rest = edge_lengths(vertices, pairs)
    farthest = np.zeros_like(rest)
    for frame in frames[motion_frames(frames.shape[0])]:  # (p,) per frame, not (t, p, 3)
        farthest = np.maximum(farthest, edge_lengths(frame, pairs))
    parted = farthest > _PARTING_RATIO * rest           # strict: coincident vertices stay
    return pairs[parted].astype(np.int64), rest[parted]


def motion_frames(count: int) -> np.ndarray:
    """Which frames of a ``count``-frame sequence :func:`build_cage` looks at.

    Returns (p,) int64 indices into the sequence, increasing: at most 35, evenly spaced,
    first and last included. A caller reading frames from disk needs only these.
    """
    return evenly_spaced_indices(count, _FRAMES)

