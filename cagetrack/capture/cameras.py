"""Calibrated pinhole cameras: projection, decomposition, file formats, synthetic rigs.

Conventions (OpenCV): a world point ``x`` maps to camera space as ``R @ x + t``; the camera
looks along +z with image x to the right and image y down; pixel ``(u, v)`` has the centre
of the top-left pixel at ``(0, 0)``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import cv2
import numpy as np

from cagetrack.errors import InputError

_DIST_LENGTHS = (0, 4, 5, 8, 12, 14)  # the coefficient counts OpenCV accepts
_ORTHO_TOL = 1e-6


@dataclass(frozen=True, eq=False, kw_only=True)
class Camera:
    """A calibrated camera; arrays are converted to read-only float64 and validated.

    Equality is identity (``eq=False``): element-wise array comparison has no single truth
    value.

    Parameters
    ----------
    name : str
        Identifier, e.g. ``"cam3"``.
    K : (3, 3) float64, pixels
        Intrinsics: upper triangular, ``K[2] == (0, 0, 1)``, positive focal lengths.
    R : (3, 3) float64
        World-to-camera rotation (orthonormal within 1e-6, determinant +1).
    t : (3,) float64, scene units
        Translation, ``x_cam = R @ x_world + t``.
    dist : (k,) float64
        OpenCV distortion coefficients, k in {0, 4, 5, 8, 12, 14}; empty means none.
    width, height : int
        Image size in pixels.

    Raises
    ------
    ValueError
        If a field has the wrong shape, is not finite, or violates the constraints above.
    """

    name: str
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(0))
    width: int
    height: int

    def __post_init__(self):
        for attr, shape in (("K", (3, 3)), ("R", (3, 3)), ("t", (3,)), ("dist", None)):
            value = np.array(getattr(self, attr), dtype=np.float64)  # a copy we may freeze
            if shape is not None and value.shape != shape:
                raise ValueError(f"camera {self.name!r}: {attr} must be {shape}, "
                                 f"got {value.shape}")
            if not np.isfinite(value).all():
                raise ValueError(f"camera {self.name!r}: {attr} has non-finite entries")
            value.setflags(write=False)
            object.__setattr__(self, attr, value)
        if self.dist.ndim != 1 or self.dist.size not in _DIST_LENGTHS:
            raise ValueError(f"camera {self.name!r}: dist must have one of {_DIST_LENGTHS} "
                             f"coefficients, got shape {self.dist.shape}")
        lower = self.K[[1, 2, 2, 2], [0, 0, 1, 2]]  # must be (0, 0, 0, 1)
        if np.abs(lower - (0.0, 0.0, 0.0, 1.0)).max() > 1e-9 \
                or self.K[0, 0] <= 0.0 or self.K[1, 1] <= 0.0:
            raise ValueError(f"camera {self.name!r}: K must be upper triangular with "
                             f"K[2] = (0, 0, 1) and positive focal lengths, got "
                             f"{self.K.tolist()}")
        err = np.abs(self.R @ self.R.T - np.eye(3)).max()
        if err > _ORTHO_TOL:
            raise ValueError(f"camera {self.name!r}: R is not orthonormal "
                             f"(max |R R^T - I| = {err:.3g})")
        if np.linalg.det(self.R) < 0.0:
            raise ValueError(f"camera {self.name!r}: R is a reflection (determinant -1)")
        for attr in ("width", "height"):
            value = getattr(self, attr)
            if isinstance(value, bool) or int(value) != value or value <= 0:
                raise ValueError(f"camera {self.name!r}: {attr} must be a positive "
                                 f"integer, got {value!r}")
            object.__setattr__(self, attr, int(value))

    @property
    def P(self) -> np.ndarray:
        """(3, 4) float64 projection matrix ``K [R | t]``."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def center(self) -> np.ndarray:
        """(3,) float64 optical centre in world coordinates, ``-R^T t``."""
        return -self.R.T @ self.t

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Camera-space z of world points.

        Parameters
        ----------
        points : (n, 3) float64, scene units

        Returns
        -------
        (n,) float64, scene units; positive in front of the camera.
        """
        return _points(points) @ self.R[2] + self.t[2]

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project world points to pixel coordinates, applying ``dist`` if it is non-zero.

        Parameters
        ----------
        points : (n, 3) float64, scene units

        Returns
        -------
        (n, 2) float64, pixels (OpenCV convention). Points at depth 0 give inf or NaN;
        points behind the camera project to mirrored positions, so filter them with
        :meth:`depth`.
        """
        points = _points(points)
        if self.dist.any() and len(points):
            rvec = cv2.Rodrigues(self.R)[0]
            uv, _ = cv2.projectPoints(np.ascontiguousarray(points), rvec, self.t, self.K,
                                      self.dist)  # OpenCV rejects strided arrays
            return uv.reshape(-1, 2).astype(np.float64)
        cam = points @ (self.K @ self.R).T + self.K @ self.t
        with np.errstate(divide="ignore", invalid="ignore"):
            return cam[:, :2] / cam[:, 2:]

    @classmethod
    def from_projection(cls, P: np.ndarray, *, width: int, height: int, name: str,
                        path: str | os.PathLike | None = None) -> Camera:
        """Decompose a projection matrix into ``K``, ``R``, ``t`` (no distortion).

        ``P`` is defined up to a (possibly negative) scale; the result has ``K[2, 2] = 1``,
        positive focal lengths and ``det(R) = +1``, and its :attr:`P` equals the input up
        to scale.

        Parameters
        ----------
        P : (3, 4) float64
            Projection matrix, pixels per scene unit.
        width, height : int
            Image size in pixels.
        name : str
            Camera name.
        path : str or os.PathLike, optional
            File ``P`` came from, named in the error.

        Raises
        ------
        InputError
            If ``P`` has non-finite entries or its left 3x3 block has rank < 3.
        """
        P = np.asarray(P, dtype=np.float64)
        if P.shape != (3, 4):
            raise ValueError(f"P must be (3, 4), got {P.shape}")
        if not np.isfinite(P).all():
            raise InputError(path, f"projection matrix of camera {name!r} has non-finite "
                                   "entries")
        sv = np.linalg.svd(P[:, :3], compute_uv=False)
        if sv[-1] <= 1e-12 * sv[0]:
            raise InputError(path, f"projection matrix of camera {name!r} is not a camera "
                                   "(left 3x3 block has rank < 3)")
        # Fix the overall sign first so that K R (not -K R) is the left block.
        if np.linalg.det(P[:, :3]) < 0.0:
            P = -P
        K, R = cv2.decomposeProjectionMatrix(P)[:2]
        K = K / K[2, 2]
        flip = np.diag(np.sign(np.diag(K)))  # K flip and flip R keep the product K R
        K, R = K @ flip, flip @ R
        if np.linalg.det(R) < 0.0:  # K R is the left block times a negative number
            R = -R
        scale = np.trace(np.linalg.solve(K, P[:, :3]) @ R.T) / 3.0
        t = np.linalg.solve(K, P[:, 3]) / scale
        K[2] = (0.0, 0.0, 1.0)  # exact zeros; the decomposition leaves ~1e-17 residue
        K[1, 0] = 0.0
        return cls(name=name, K=K, R=R, t=t, width=width, height=height)


def _points(points) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (n, 3), got {points.shape}")
    return points


def check_in_front(camera: Camera, points: np.ndarray, *,
                   path: str | os.PathLike | None = None) -> None:
    """Raise if most points are behind the camera (a camera looking away, or a sign error).

    Parameters
    ----------
    camera : Camera
    points : (n, 3) float64, scene units
        E.g. the subject's mesh vertices.
    path : str or os.PathLike, optional
        File the camera came from, named in the error.

    Raises
    ------
    InputError
        If more than half of the points have depth <= 0.
    """
    behind = int((camera.depth(points) <= 0.0).sum())
    n = len(points)
    if 2 * behind > n:
        raise InputError(path, f"camera {camera.name!r} has {behind} of {n} points behind "
                               "it (depth <= 0): it looks away from the subject")

