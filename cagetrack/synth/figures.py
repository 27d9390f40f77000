"""Procedural figures: a capsule limb and its bending at the middle, and unions of
capsules (bodies with limbs) meshed from their signed distance."""

from __future__ import annotations

import numpy as np


def capsule(*, length: float = 1.0, radius: float = 0.12, around: int = 24,
            along: int = 24, cap_rings: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented capsule along the x axis, centred at the origin.

    Parameters
    ----------
    length : float, keyword-only
        Length of the cylindrical part, scene units.
    radius : float, keyword-only
    around, along, cap_rings : int, keyword-only
        Vertices per ring, rings on the cylinder, rings on each hemispherical cap.

    Returns
    -------
    vertices : (m, 3) float64
    faces : (f, 3) int64
    """
    phi = np.linspace(0.0, np.pi / 2, cap_rings + 1)[1:]   # angle from the pole, to the equator
    cap_x = radius * np.cos(phi)
    cap_r = radius * np.sin(phi)
    xs = np.concatenate([-length / 2 - cap_x, np.linspace(-length / 2, length / 2, along)[1:-1],
                         length / 2 + cap_x[::-1]])
    rs = np.concatenate([cap_r, np.full(along - 2, radius), cap_r[::-1]])
    theta = np.linspace(0.0, 2 * np.pi, around, endpoint=False)
    rings = np.stack([np.repeat(xs, around), np.outer(rs, np.cos(theta)).ravel(),
                      np.outer(rs, np.sin(theta)).ravel()], axis=1)
    poles = np.array([[-length / 2 - radius, 0, 0], [length / 2 + radius, 0, 0]])
    vertices = np.vstack([rings, poles])
    n_rings = xs.size
    south, north = n_rings * around, n_rings * around + 1
    j = np.arange(around)
    jn = (j + 1) % around
    r = np.arange(n_rings - 1)[:, None] * around
    a, b, c, d = r + j, r + jn, r + around + j, r + around + jn
    quads = np.concatenate([np.stack([a, b, c], -1), np.stack([b, d, c], -1)], axis=1)
    last = (n_rings - 1) * around
    faces = np.vstack([
        np.stack([np.full(around, south), jn, j], -1),
        quads.reshape(-1, 3),
        np.stack([np.full(around, north), last + j, last + jn], -1),
    ]).astype(np.int64)
    return vertices, faces


def bend(vertices: np.ndarray, angles: np.ndarray, *, blend: float = 0.15) -> np.ndarray:
    """Bend the +x half of a shape about the z axis at the origin, like an elbow.

    A two-bone linear blend skin: the rest position and the position turned by the
    frame's angle are mixed with a weight ``w(x)``, a smoothstep from 0 at ``x = -blend``
    to 1 at ``x = +blend``, so the joint deforms smoothly and thins a little, as skinned
    limbs do.

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
    angles : (F,) float array, radians
    blend : float, keyword-only
        Half-width of the blended joint region, scene units.

    Returns
    -------
    (F, m, 3) float64
    """
    v = np.asarray(vertices, dtype=np.float64)
    s = np.clip((v[:, 0] + blend) / (2 * blend), 0.0, 1.0)
    w = (s * s * (3 - 2 * s))[None, :, None]
    ang = np.asarray(angles, dtype=np.float64)
    cos, sin, zero, one = np.cos(ang), np.sin(ang), np.zeros_like(ang), np.ones_like(ang)
    rot = np.stack([np.stack([cos, -sin, zero], -1), np.stack([sin, cos, zero], -1),
                    np.stack([zero, zero, one], -1)], -2)             # (F, 3, 3)
    turned = np.einsum("fij,mj->fmi", rot, v)
    return (1 - w) * v[None] + w * turned



def capsule_union(parts: list[tuple], *, box: tuple[tuple, tuple], voxel: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The surface of a union of capsules, meshed from its signed distance (MeshLab).

    Parameters
    ----------
    parts : list of ((3,) a, (3,) b, radius)
        Capsules from point a to point b, scene units.
    box : ((3,) lower, (3,) upper), keyword-only
        The box the surface is meshed in.
    voxel : float, keyword-only
        Voxel size of the marching cubes, scene units.

    Returns
    -------
    vertices : (m, 3) float64
    faces : (f, 3) int64, outward-oriented
    """
    import pymeshlab

    expr = _capsule_distance(*parts[0])
    for part in parts[1:]:
        expr = f"min({expr}, {_capsule_distance(*part)})"
    (x0, y0, z0), (x1, y1, z1) = box
    ms = pymeshlab.MeshSet()
    ms.create_implicit_surface(voxelsize=voxel, minx=x0, maxx=x1, miny=y0, maxy=y1,
                               minz=z0, maxz=z1, expr=expr)
    ms.meshing_merge_close_vertices()
    ms.meshing_remove_null_faces()
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))


def _capsule_distance(a, b, radius: float) -> str:
    """muparser expression of the signed distance to the capsule from a to b."""
    (ax, ay, az), (bx, by, bz) = a, b
    dx, dy, dz = bx - ax, by - ay, bz - az
    t = (f"max(0, min(1, ((x-({ax}))*({dx}) + (y-({ay}))*({dy}) + (z-({az}))*({dz}))"
         f" / {dx * dx + dy * dy + dz * dz}))")
    return (f"(sqrt((x-({ax})-{t}*({dx}))^2 + (y-({ay})-{t}*({dy}))^2"
            f" + (z-({az})-{t}*({dz}))^2) - {radius})")


def arm_at_side(*, gap: float = 0.005, voxel: float = 0.015) -> tuple[np.ndarray, np.ndarray]:
    """A torso with one arm hanging beside it, its forearm ``gap`` from the torso.

    Capsules (metres, y up): a torso of radius 0.15 from y = 0.2 to 1.0 on the y axis, a
    shoulder out to x = 0.28 at y = 0.985, an upper arm down to an elbow at y = 0.625
    and a forearm of radius 0.045 from there down to y = 0.3, parallel to the torso.
    Meshed from their signed distance with the forearm 5 cm from the torso (every vertex
    then projected onto the capsules), then the forearm is moved towards the torso, the
    upper arm bending with it, until its closest vertex is ``gap`` of the bounding-box
    diagonal (about 1.24) from the torso's surface over the forearm's whole length. A
    window under the shoulder stays open, so the figure has genus 0 while a cage that
    joins the forearm to the torso has genus 1.

    Parameters
    ----------
    gap : float, keyword-only
        Forearm to torso, as a fraction of the bounding-box diagonal, > 0.
    voxel : float, keyword-only
        Voxel size of the marching cubes, metres: about the edge length.

    Returns
    -------
    vertices : (m, 3) float64, metres
    faces : (f, 3) int64, outward-oriented
    """
    torso, forearm, apart = 0.15, 0.045, 0.05
    x = torso + forearm + apart
    parts = [((0.0, 0.2, 0.0), (0.0, 1.0, 0.0), torso),
             ((0.0, 0.985, 0.0), (0.28, 0.985, 0.0), 0.05),
             ((0.28, 0.985, 0.0), (0.28, 0.625, 0.0), 0.048),
             ((0.28, 0.625, 0.0), (x, 0.625, 0.0), forearm),
             ((x, 0.625, 0.0), (x, 0.3, 0.0), forearm)]
    v, f = capsule_union(parts, box=((-0.2, 0.0, -0.2), (0.4, 1.2, 0.2)), voxel=voxel)
    for _ in range(2):       # marching cubes places vertices up to half a voxel off
        distance, direction = _capsules_distance(v, parts)
        v = v - distance[:, None] * direction
    # The move: all of it beyond the gap's middle below y = 0.65, none above y = 0.8.
    s = np.clip((0.8 - v[:, 1]) / 0.15, 0.0, 1.0)
    t = np.clip((v[:, 0] - torso) / apart, 0.0, 1.0)
    weight = s * s * (3 - 2 * s) * t * t * (3 - 2 * t)
    arm = (v[:, 0] > torso + apart / 2) & (v[:, 1] < 0.65)
    shift = 0.0
    for _ in range(30):      # the diagonal shrinks with the shift: a fixed point
        moved = v - shift * weight[:, None] * [1.0, 0.0, 0.0]
        clear = np.hypot(moved[arm, 0], moved[arm, 2]).min() - torso
        shift += clear - gap * float(np.linalg.norm(np.ptp(moved, axis=0)))
    return v - shift * weight[:, None] * np.array([1.0, 0.0, 0.0]), f


def _capsules_distance(points: np.ndarray, parts: list[tuple]) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (q,) of points (q, 3) to a union of capsules, and its unit gradient."""
    best = np.full(points.shape[0], np.inf)
    direction = np.zeros_like(points)
    for a, b, radius in parts:
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        t = np.clip((points - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        offset = points - (a + t[:, None] * (b - a))
        length = np.linalg.norm(offset, axis=1)
        closer = length - radius < best
        best[closer] = length[closer] - radius
        direction[closer] = offset[closer] / length[closer, None]
    return best, direction


def torus(*, major: float = 0.3, minor: float = 0.1, around: int = 48,
          tube: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented torus about the y axis, centred at the origin: genus 1.

    Parameters
    ----------
    major : float, keyword-only
        Distance from the centre to the tube's axis, scene units.
    minor : float, keyword-only
        The tube's radius, scene units, below ``major``.
    around, tube : int, keyword-only
        Vertices around the y axis and around the tube.

    Returns
    -------
    vertices : (around * tube, 3) float64
    faces : (2 * around * tube, 3) int64
    """
    u = np.repeat(np.linspace(0.0, 2 * np.pi, around, endpoint=False), tube)
    w = np.tile(np.linspace(0.0, 2 * np.pi, tube, endpoint=False), around)
    ring = major + minor * np.cos(w)
    vertices = np.stack([ring * np.cos(u), minor * np.sin(w), ring * np.sin(u)], axis=1)
    i, j = np.divmod(np.arange(around * tube), tube)
    a, b = i * tube + j, i * tube + (j + 1) % tube
    c, d = ((i + 1) % around) * tube + j, ((i + 1) % around) * tube + (j + 1) % tube
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([b, d, c], 1)])
    return vertices, faces.astype(np.int64)
