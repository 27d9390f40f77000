"""Visual hulls: the volume the silhouettes carve, and points on its surface.

A point is inside a camera's silhouette when it lies in front of the camera and the
pixel nearest its projection (OpenCV convention: pixel ``(x, y)`` has its centre at
``(x, y)``) is in the image and set; it is inside the visual hull when it is inside
every camera's silhouette. The hull contains the subject and touches it only along the
rims the cameras see as contours; elsewhere, in concavities and where few cameras look,
it bulges out.
"""

from __future__ import annotations

import numpy as np

from cagetrack.capture.cameras import Camera

_CHUNK = 1 << 20   # voxels tested at once: bounds temporary memory (~100 MB)
_BLOCK = 8         # edge in voxels of the blocks carve decides at once where it can
_PAD = 3           # voxels of grid around the bounding box


def in_silhouettes(points: np.ndarray, masks: list[np.ndarray],
                   cameras: list[Camera]) -> np.ndarray:
    """Which points are inside every camera's silhouette (see the module docstring).

    Parameters
    ----------
    points : (n, 3) float array, scene units
    masks : list of (height, width) bool arrays
        One silhouette per camera, of that camera's image size.
    cameras : list of Camera
        Same order as ``masks``.

    Returns
    -------
    (n,) bool
    """
    points = np.asarray(points, dtype=np.float64)
    if len(masks) != len(cameras):
        raise ValueError(f"{len(masks)} masks for {len(cameras)} cameras")
    alive = np.arange(points.shape[0])            # inside every camera tested so far
    for cam, mask in zip(cameras, masks):
        if mask.shape != (cam.height, cam.width):
            raise ValueError(f"camera {cam.name!r}: mask is {mask.shape}, the image is "
                             f"{(cam.height, cam.width)}")
        p = points[alive]
        with np.errstate(invalid="ignore"):
            x, y = np.rint(cam.project(p)).T
            ok = ((cam.depth(p) > 0.0) & (x >= 0) & (x < cam.width)
                  & (y >= 0) & (y < cam.height))
        ok[ok] = mask[y[ok].astype(np.int64), x[ok].astype(np.int64)]
        alive = alive[ok]
    inside = np.zeros(points.shape[0], dtype=bool)
    inside[alive] = True
    return inside


def carve(masks: list[np.ndarray], cameras: list[Camera], *, origin, voxel: float,
          shape: tuple[int, int, int]) -> np.ndarray:
    """Occupancy of a voxel grid: a voxel is kept when its centre is inside the hull.

    Exactly as testing every voxel centre with :func:`in_silhouettes`, but blocks of
    8 x 8 x 8 voxels (``_BLOCK``) are decided at once where they can be: a block
    projects into the convex hull of its corners' projections, so the pixels nearest
    its voxel centres lie in the rounded bounding rectangle of those; a block is carved
    when that rectangle holds no set pixel in some camera, kept when it is all set in
    every camera, and only the others are tested voxel by voxel.

    Parameters
    ----------
    masks, cameras
        As for :func:`in_silhouettes`.
    origin : (3,) float, scene units, keyword-only
        Centre of voxel ``(0, 0, 0)``; voxel ``(i, j, k)`` is centred at
        ``origin + voxel * (i, j, k)``.
    voxel : float, scene units, keyword-only
        Edge length, > 0.
    shape : (3,) ints, keyword-only
        Number of voxels along x, y, z.

    Returns
    -------
    shape bool
    """
    origin = np.asarray(origin, dtype=np.float64)
    if not voxel > 0 or origin.shape != (3,) or len(shape) != 3 or min(shape) < 1:
        raise ValueError(f"need voxel > 0, a (3,) origin and 3 positive sizes; got "
                         f"voxel={voxel}, origin={origin.tolist()}, shape={shape}")
    shape = tuple(int(n) for n in shape)
    blocks = tuple(-(-n // _BLOCK) for n in shape)
    first = np.stack(np.unravel_index(np.arange(np.prod(blocks)), blocks), axis=1) * _BLOCK
    last = np.minimum(first + _BLOCK, shape) - 1                       # voxel indices
    state = np.ones(len(first), dtype=np.int8)     # 1 kept, 0 carved, -1 to test
    for cam, mask in zip(cameras, masks):
        seen = _block_state(first, last, origin, voxel, cam, mask)
        state[seen == 0] = 0
        state[(state == 1) & (seen == -1)] = -1
    occupied = np.zeros(shape, dtype=bool)
    for b in np.flatnonzero(state == 1):
        (i0, j0, k0), (i1, j1, k1) = first[b], last[b] + 1
        occupied[i0:i1, j0:j1, k0:k1] = True
    mixed = np.flatnonzero(state == -1)
    if len(mixed):
        offsets = np.stack(np.unravel_index(np.arange(_BLOCK ** 3), (_BLOCK,) * 3), axis=1)
        per_chunk = max(1, _CHUNK // _BLOCK ** 3)
        for start in range(0, len(mixed), per_chunk):
            index = (first[mixed[start:start + per_chunk], None, :] + offsets).reshape(-1, 3)
            index = index[(index < shape).all(axis=1)]
            inside = in_silhouettes(origin + voxel * index, masks, cameras)
            occupied[tuple(index[inside].T)] = True
    return occupied


def _block_state(first, last, origin, voxel, cam, mask) -> np.ndarray:
    """Per block, in one camera: 0 all voxel centres outside, 1 all inside, -1 unknown."""
    corners = np.stack([np.where(np.array(bits, bool), last, first)
                        for bits in np.ndindex(2, 2, 2)], axis=1)           # (b, 8, 3)
    points = origin + voxel * corners.reshape(-1, 3)
    state = np.full(len(first), -1, dtype=np.int8)
    in_front = (cam.depth(points).reshape(-1, 8) > 0.0).all(axis=1)
    if cam.dist.any():              # projections of a block need not stay convex
        return state
    with np.errstate(invalid="ignore", divide="ignore"):
        uv = np.rint(cam.project(points)).reshape(-1, 8, 2)
    uv[~in_front] = 0.0                             # undefined; those stay unknown
    lo, hi = uv.min(axis=1), uv.max(axis=1)
    size = np.array([cam.width, cam.height])
    c_lo = np.clip(lo, 0, size).astype(np.int64)                  # pixel rectangle,
    c_hi = np.clip(hi + 1, 0, size).astype(np.int64)              # clipped, half-open
    table = np.zeros((cam.height + 1, cam.width + 1), dtype=np.int64)
    table[1:, 1:] = mask.cumsum(axis=0).cumsum(axis=1)
    count = (table[c_hi[:, 1], c_hi[:, 0]] - table[c_lo[:, 1], c_hi[:, 0]]
             - table[c_hi[:, 1], c_lo[:, 0]] + table[c_lo[:, 1], c_lo[:, 0]])
    full = np.prod(hi + 1 - lo, axis=1)
    state[in_front & (count == 0)] = 0
    state[in_front & (count == full)] = 1         # only when the rectangle is in the image
    return state


def hull_points(masks: list[np.ndarray], cameras: list[Camera], bounds, *, voxels: int,
                count: int, rng: np.random.Generator,
                bisections: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Points on the surface of the visual hull carved on a voxel grid.

    The grid has ``voxels`` cells along the diagonal of ``bounds`` and covers it with
    a margin of a few voxels; where the hull reaches the grid's border it is left open
    (no points there). A surface point is placed on every grid line between a kept and
    a carved voxel, by ``bisections`` bisection steps against the silhouettes on the
    segment between their centres, so it lies within ``voxel / 2**(bisections + 1)``
    of the hull's surface along that line. Grid lines cross a surface
    ``|n_x| + |n_y| + |n_z|`` times as densely as an axis-aligned one, so the points
    are up to about 1.7 times denser where the surface faces a grid diagonal.

    Parameters
    ----------
    masks, cameras
        As for :func:`in_silhouettes`.
    bounds : (2, 3) float, scene units
        The subject's bounding box, ``(lo, hi)``.
    voxels : int, keyword-only
        Grid cells along the bounding-box diagonal, >= 1.
    count : int, keyword-only
        Points wanted; fewer when the grid has fewer transitions.
    rng : numpy.random.Generator, keyword-only
        Chooses which transitions are kept, and their order.
    bisections : int, keyword-only
        Bisection steps per point, >= 0.

    Returns
    -------
    points : (p, 3) float64, scene units, p = min(count, transitions), shuffled
    outward : (p, 3) float64
        The unit grid axis each point's grid line leaves the hull along.

    Raises
    ------
    ValueError
        If the silhouettes carve nothing inside the grid.
    """
    lo, hi = np.asarray(bounds, dtype=np.float64)
    if int(voxels) != voxels or voxels < 1:
        raise ValueError(f"voxels must be an integer >= 1, got {voxels}")
    voxel = float(np.linalg.norm(hi - lo)) / voxels
    if not voxel > 0:
        raise ValueError("the bounding box is a single point")
    origin = lo - _PAD * voxel
    shape = tuple(int(n) for n in np.ceil((hi - lo) / voxel).astype(int) + 2 * _PAD + 1)
    occupied = carve(masks, cameras, origin=origin, voxel=voxel, shape=shape).astype(np.int8)
    inner, step = [], []                  # a kept voxel and the step to its carved neighbour
    for axis in range(3):
        change = np.diff(occupied, axis=axis)              # -1: kept then carved along +axis
        for sign in (-1, 1):
            lower = np.argwhere(change == sign)
            lower[:, axis] += sign == 1                    # the kept one of the pair
            inner.append(lower)
            step.append(np.tile(np.eye(3)[axis] * -sign, (len(lower), 1)))
    inner, step = np.vstack(inner), np.vstack(step)
    if not len(inner):
        raise ValueError("the silhouettes carve nothing inside the grid: the visual hull "
                         "is empty")
    pick = rng.permutation(len(inner))[:count]
    a = origin + voxel * inner[pick]                       # inside
    b = a + voxel * step[pick]                             # outside
    for _ in range(bisections):
        mid = (a + b) / 2
        inside = in_silhouettes(mid, masks, cameras)
        a[inside], b[~inside] = mid[inside], mid[~inside]
    return (a + b) / 2, step[pick]
