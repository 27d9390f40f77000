"""Calibrated pinhole cameras: projection, decomposition, file formats, synthetic rigs.

Conventions (OpenCV): a world point ``x`` maps to camera space as ``R @ x + t``; the camera
looks along +z with image x to the right and image y down; pixel ``(u, v)`` has the centre
of the top-left pixel at ``(0, 0)``.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import yaml

from cagetrack.atomic import write_text
from cagetrack.errors import InputError

_SCHEMA_PATH = Path(__file__).resolve().parent.parent / "schemas" / "cameras.schema.yaml"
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


def read_pmat(path: str | os.PathLike) -> np.ndarray:
    """Read an MIT-dataset ``Camera{n}.Pmat.cal`` file: 12 numbers, 3 rows of 4.

    Returns
    -------
    (3, 4) float64 projection matrix.

    Raises
    ------
    InputError
        If the file is missing or unreadable, or does not hold exactly 12 finite numbers.
    """
    path = Path(path)
    try:
        tokens = path.read_text(encoding="utf-8").split()
    except OSError as exc:
        raise InputError(path, f"cannot read projection matrix ({exc.strerror or exc})") \
            from None
    except UnicodeDecodeError:
        raise InputError(path, "not a text file") from None
    if len(tokens) != 12:
        raise InputError(path, f"expected 12 numbers (3 rows of 4), found {len(tokens)} "
                               "fields")
    try:
        P = np.array(tokens, dtype=np.float64).reshape(3, 4)
    except ValueError:
        bad = next(tok for tok in tokens if not _is_float(tok))
        raise InputError(path, f"not a number: {bad!r}") from None
    if not np.isfinite(P).all():
        raise InputError(path, "projection matrix has non-finite entries")
    return P


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


@functools.cache
def _validator() -> jsonschema.Draft202012Validator:
    schema = yaml.safe_load(_SCHEMA_PATH.read_text(encoding="utf-8"))
    return jsonschema.Draft202012Validator(schema)


def read_cameras_file(path: str | os.PathLike) -> list[Camera]:
    """Read a cameras YAML file (``schemas/cameras.schema.yaml``).

    Returns
    -------
    list of Camera, in file order.

    Raises
    ------
    InputError
        One line naming the file and, for schema violations, the JSON path of the problem
        (e.g. ``$.cameras[1].K``): missing file, invalid YAML, schema violation, a rotation
        that is not orthonormal, non-positive image size, duplicate names.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(path, f"cannot read cameras file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError(path, "not a text file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(path, f"invalid YAML{where}: {problem}") from None
    error = jsonschema.exceptions.best_match(_validator().iter_errors(doc))
    if error is not None:
        if error.validator in ("oneOf", "anyOf"):
            # jsonschema would print the whole instance; the schema's description says
            # what was expected.
            message = "expected: " + error.schema.get("description", "one of the alternatives")
        else:
            message = error.message
        message = " ".join(message.split())
        message = message if len(message) <= 240 else message[:237] + "..."
        raise InputError(path, f"{error.json_path}: {message}")
    cameras = []
    for i, entry in enumerate(doc["cameras"]):
        try:
            if "P" in entry:
                cam = Camera.from_projection(entry["P"], width=entry["width"],
                                             height=entry["height"], name=entry["name"])
            else:
                cam = Camera(name=entry["name"], K=entry["K"], R=entry["R"], t=entry["t"],
                             dist=entry.get("dist", ()), width=entry["width"],
                             height=entry["height"])
        except ValueError as exc:  # InputError included: its path is None here
            raise InputError(path, f"$.cameras[{i}]: {exc}") from None
        cameras.append(cam)
    _check_unique_names(cameras, path)
    return cameras


def write_cameras_file(path: str | os.PathLike, cameras: list[Camera]) -> None:
    """Write cameras atomically as YAML in the ``K``, ``R``, ``t``, ``dist`` form.

    Floats are written with ``repr`` precision, so reading the file back gives identical
    arrays.

    Raises
    ------
    ValueError
        If two cameras share a name.
    """
    _check_unique_names(cameras, None)
    entries = []
    for cam in cameras:
        entry = {"name": cam.name, "width": cam.width, "height": cam.height,
                 "K": cam.K.tolist(), "R": cam.R.tolist(), "t": cam.t.tolist()}
        if cam.dist.size:
            entry["dist"] = cam.dist.tolist()
        entries.append(entry)
    text = yaml.safe_dump({"format_version": 1, "cameras": entries}, sort_keys=False,
                          default_flow_style=None)
    write_text(path, text)


def _check_unique_names(cameras: list[Camera], path) -> None:
    names = [cam.name for cam in cameras]
    dup = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if dup is not None:
        raise InputError(path, f"duplicate camera name {dup!r}")


def ring_cameras(n: int, *, center, radius: float, height_offset: float, up=(0.0, 1.0, 0.0),
                 width: int, height: int, fov_deg: float = 40.0,
                 prefix: str = "cam") -> list[Camera]:
    """Cameras evenly spaced on a horizontal ring, all looking at ``center``, images upright.

    Camera ``i`` sits at ``center + height_offset * up + radius * (cos a e1 + sin a e2)``
    with ``a = 2 pi i / n``, where ``e1`` is the world axis least aligned with ``up``
    made perpendicular to it and ``e2 = up x e1``. Image y points along the projection of
    ``-up``, so the world up axis points to smaller image y.

    Parameters
    ----------
    n : int
        Number of cameras, >= 1.
    center : (3,) float64, scene units
        Point every camera looks at; it projects to the image centre
        ``((width - 1) / 2, (height - 1) / 2)``.
    radius : float, scene units
        Ring radius, > 0.
    height_offset : float, scene units
        Ring height above ``center`` along ``up``.
    up : (3,) float64
        World up direction (need not be unit length).
    width, height : int
        Image size in pixels.
    fov_deg : float
        Vertical field of view (across ``height``) in degrees, in (0, 180); square pixels.
    prefix : str
        Names are ``prefix`` + index, zero-padded to equal length.

    Returns
    -------
    list of n Camera without distortion.
    """
    center = np.asarray(center, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    if center.shape != (3,) or up.shape != (3,):
        raise ValueError(f"center and up must be (3,), got {center.shape} and {up.shape}")
    if n < 1 or radius <= 0.0 or not 0.0 < fov_deg < 180.0 or not np.linalg.norm(up) > 0.0:
        raise ValueError(f"need n >= 1, radius > 0, 0 < fov_deg < 180 and non-zero up; got "
                         f"n={n}, radius={radius}, fov_deg={fov_deg}, up={up.tolist()}")
    up = up / np.linalg.norm(up)
    e1 = np.eye(3)[np.argmin(np.abs(up))]
    e1 = e1 - (e1 @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    angles = 2.0 * np.pi * np.arange(n) / n
    centers = (center + height_offset * up
               + radius * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2))
    forward = center - centers
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    right = np.cross(forward, up)  # x = y cross z with y = -up
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    down = np.cross(forward, right)
    rotations = np.stack([right, down, forward], axis=1)  # rows: camera axes in world
    focal = 0.5 * height / np.tan(np.radians(fov_deg) / 2.0)
    K = np.array([[focal, 0.0, (width - 1) / 2.0],
                  [0.0, focal, (height - 1) / 2.0],
                  [0.0, 0.0, 1.0]])
    digits = len(str(n - 1))
    return [Camera(name=f"{prefix}{i:0{digits}d}", K=K, R=R, t=-R @ c, width=width,
                   height=height)
            for i, (R, c) in enumerate(zip(rotations, centers))]
