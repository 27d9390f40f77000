"""Where a wide search for a lost frame starts: the last reliable cage (the last frame's
after a run of unreliable ones) turned about the vertical through its centre, for a body
that turned faster than it was followed (from a few cameras' silhouettes, a turn shows
little from frame to frame until it is far off).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# Turns tried either way, degrees: together with the unturned start they cover about
# +-50 degrees within half the spacing.
TURNS = (20.0, 40.0)

# Unreliable frames in a row after which the last reliable cage is too old to search
# from (the body moved on since); the last frame's cage is searched from instead.
STALE = 5


def cameras_up(cameras: list) -> np.ndarray | None:
    """The world's up direction as the cameras see it: the mean of their image's up
    (minus each rotation's second row), (3,) unit; None without cameras or when they
    do not agree on one (their mean shorter than half a unit)."""
    if not cameras:
        return None
    up = -np.mean([np.asarray(c.R, dtype=np.float64)[1] for c in cameras], axis=0)
    length = float(np.linalg.norm(up))
    return up / length if length >= 0.5 else None


def turned(cage: np.ndarray, up: np.ndarray, turns=TURNS) -> list[np.ndarray]:
    """The (n, 3) ``cage`` turned by each of ``turns`` degrees, either way, about the
    axis ``up`` (3,) through its vertices' mean: 2 * len(turns) cages."""
    centre = cage.mean(axis=0)
    out = []
    for angle in turns:
        for sign in (1.0, -1.0):
            r = Rotation.from_rotvec(np.radians(sign * angle) * up).as_matrix()
            out.append((cage - centre) @ r.T + centre)
    return out
