"""The fitted animation as a USD stage: the regenerated mesh and the cage, time-sampled.

The layout (``schemas/usd_animation.yaml``): a root Xform named after the capture (the
default prim) holding two ``Mesh`` prims, ``Mesh`` (the regenerated template) and
``Cage``, whose ``points`` and ``extent`` are sampled at every frame. Time codes are the
capture's frame numbers, played at its frame rate, so the file opens at the right speed
in usdview, Blender, Houdini, Maya or any USD pipeline. Both meshes are plain polygons
(subdivision scheme ``none``), counter-clockwise seen from outside.
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Callable, Iterator

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from cagetrack import __version__
from cagetrack.io.atomic import atomic_path

FORMAT = "cagetrack_usd_animation"
FORMAT_VERSION = 1
_METERS_PER_UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001, "km": 1000.0, "in": 0.0254,
                    "ft": 0.3048}
MESH_COLOR = (0.85, 0.72, 0.62)
CAGE_COLOR = (1.0, 0.55, 0.0)
CAGE_OPACITY = 0.3


def meters_per_unit(units: str) -> float:
    """Metres per scene unit for a capture's ``units`` (m, cm, mm, km, in, ft).

    Raises
    ------
    ValueError
        For another unit: USD needs the scale of the scene.
    """
    if units not in _METERS_PER_UNIT:
        raise ValueError(f"unit {units!r} has no known length in metres "
                         f"(known: {', '.join(_METERS_PER_UNIT)})")
    return _METERS_PER_UNIT[units]


def write_usd(path: str | os.PathLike, *, name: str, frames: np.ndarray, fps: float,
              mesh_points: np.ndarray, mesh_faces: np.ndarray, cage_points: np.ndarray,
              cage_faces: np.ndarray, up: str = "y", units: str = "m") -> None:
    """Write the animation as a USD file atomically (binary crate for ``.usd``/``.usdc``,
    text for ``.usda``).

    Parameters
    ----------
    path : str or os.PathLike
    name : str
        Capture name; the root prim's name (made a valid USD identifier).
    frames : (F,) int
        Frame numbers, increasing: the time codes.
    fps : float
        Frames per second, > 0.
    mesh_points : (F, m, 3) float, scene units
        The regenerated mesh of every frame (stored as float32, as USD points are).
    mesh_faces : (f, 3) int
    cage_points : (F, n, 3) float, scene units
        The fitted cage of every frame.
    cage_faces : (k, 3) int
    up : str
        World up axis ``x``, ``y`` or ``z``. USD has only Y- and Z-up stages: an x-up
        scene is written Y-up under a root rotation of +90 degrees about Z.
    units : str
        Length unit (see :func:`meters_per_unit`).

    Raises
    ------
    ValueError
        For inconsistent shapes, non-increasing frames, a bad ``fps``, ``up`` or ``units``.
    """
    with point_cache(path, name=name, frames=frames, fps=fps, mesh_faces=mesh_faces,
                     cage_points=cage_points, cage_faces=cage_faces, up=up,
                     units=units) as add:
        add(mesh_points)


@contextlib.contextmanager
def point_cache(path: str | os.PathLike, *, name: str, frames: np.ndarray, fps: float,
                mesh_faces: np.ndarray, cage_points: np.ndarray, cage_faces: np.ndarray,
                up: str = "y", units: str = "m") -> Iterator[Callable[[np.ndarray], None]]:
    """:func:`write_usd` with the meshes given a block of frames at a time.

    Yields ``add(mesh_points)``, which takes the next frames' meshes, (b, m, 3) float
    (scene units), in order; the file is saved after each block, so that no more than one
    block of points is held in memory (USD keeps a layer's unsaved values, and reads
    saved ones from the file when asked). The file holds what :func:`write_usd` writes of
    all the blocks at once; it is renamed into place when every frame is in.

    Raises
    ------
    ValueError
        As :func:`write_usd`, also for more or fewer meshes than frames.
    """
    frames = checked_scene(frames, fps, up, units)
    cage_points, cage_faces = checked_mesh("cage", cage_points, cage_faces, frames.size)
    mesh_faces = checked_faces("mesh", mesh_faces)
    with atomic_path(path) as tmp:
        stage, root = new_stage(tmp, name=name, frames=frames, fps=fps, up=up, units=units,
                                fmt=FORMAT, version=FORMAT_VERSION)
        mesh = define_mesh(stage, root.GetPath().AppendChild("Mesh"), mesh_faces, MESH_COLOR,
                           sampled=True)
        cage = define_mesh(stage, root.GetPath().AppendChild("Cage"), cage_faces, CAGE_COLOR,
                           sampled=True)
        set_points(cage, frames, cage_points)
        see_through(cage)
        cache = _Blocks(stage, mesh, frames, mesh_faces)
        del stage
        yield cache.add
        cache.close()  # saves, and releases the layer before the file is renamed


class _Blocks:
    """The mesh of a :func:`point_cache`, sampled a block of frames at a time."""

    def __init__(self, stage, mesh, frames, faces):
        self.stage, self.mesh, self.frames, self.faces = stage, mesh, frames, faces
        self.done, self.vertices = 0, None

    def add(self, points: np.ndarray) -> None:
        points = np.asarray(points, dtype=np.float64)
        count = points.shape[0] if points.ndim == 3 else -1
        left = self.frames.size - self.done
        if not 0 <= count <= left or self.vertices not in (None, points.shape[1]):
            raise ValueError(f"mesh points must be (b, {self.vertices or 'm'}, 3) for at "
                             f"most the {left} frames left, got {points.shape}")
        checked_mesh("mesh", points, self.faces, count)
        self.vertices = points.shape[1]
        set_points(self.mesh, self.frames[self.done:self.done + count], points)
        self.stage.GetRootLayer().Save()
        self.done += count

    def close(self) -> None:
        if self.done != self.frames.size:
            raise ValueError(f"mesh points of {self.done} frames, expected "
                             f"{self.frames.size}")
        self.stage.GetRootLayer().Save()
        self.stage = self.mesh = None


def checked_scene(frames, fps: float, up: str, units: str) -> np.ndarray:
    """``frames`` as an array, checked with ``fps``, ``up`` and ``units`` (ValueError if
    bad)."""
    frames = np.asarray(frames)
    if frames.ndim != 1 or frames.size == 0 or (frames.size > 1 and np.diff(frames).min() <= 0):
        raise ValueError(f"frames must be a non-empty increasing (F,) array, got {frames!r}")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    if up not in ("x", "y", "z"):
        raise ValueError(f"up must be x, y or z, got {up!r}")
    meters_per_unit(units)
    return frames


def new_stage(tmp, *, name: str, frames: np.ndarray, fps: float, up: str, units: str,
              fmt: str, version: int, root_type=UsdGeom.Xform):
    """A new USD stage at ``tmp`` with cagetrack's layer metadata and its root prim.

    Time codes are frame numbers played at ``fps``; the up axis and metres per unit come
    from the capture (an x-up capture is Y-up under a root rotation of +90 degrees about
    Z); ``customLayerData`` names the format ``fmt`` and its ``version``. The root prim,
    of schema ``root_type`` (an Xformable), is named after the capture and is the default
    prim.

    Returns
    -------
    stage : Usd.Stage
    root : ``root_type``
    """
    stage = Usd.Stage.CreateNew(str(tmp))
    stage.SetStartTimeCode(float(frames[0]))
    stage.SetEndTimeCode(float(frames[-1]))
    stage.SetTimeCodesPerSecond(float(fps))
    stage.SetFramesPerSecond(float(fps))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up == "z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit(units))
    stage.GetRootLayer().customLayerData = {
        "format": fmt, "format_version": version,
        "cagetrack_version": __version__, "capture": name, "units": units}
    root = root_type.Define(stage, Sdf.Path.absoluteRootPath.AppendChild(_identifier(name)))
    if up == "x":
        UsdGeom.Xformable(root.GetPrim()).AddRotateZOp().Set(90.0)
    stage.SetDefaultPrim(root.GetPrim())
    return stage, root


def checked_faces(label, faces) -> np.ndarray:
    """``faces`` as an array, checked to be (f, 3) integers (ValueError if not)."""
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
        raise ValueError(f"{label} faces must be (f, 3) integers, got {faces.shape} "
                         f"{faces.dtype}")
    return faces


def checked_mesh(label, points, faces, count) -> tuple[np.ndarray, np.ndarray]:
    """(points, faces) of a mesh, checked: points (count, m, 3) finite, faces (f, 3)."""
    points = np.asarray(points, dtype=np.float64)
    faces = checked_faces(label, faces)
    if points.ndim != 3 or points.shape[0] != count or points.shape[2] != 3:
        raise ValueError(f"{label} points must be ({count}, m, 3), got {points.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= points.shape[1]):
        raise ValueError(f"{label} faces index vertices outside 0..{points.shape[1] - 1}")
    if not np.isfinite(points).all():
        raise ValueError(f"{label} points have non-finite coordinates")
    return points, faces


def define_mesh(stage, path, faces: np.ndarray, color, *, sampled: bool = False
                ) -> UsdGeom.Mesh:
    """A Mesh prim at ``path``: triangles ``faces``, a constant ``color``, and with
    ``sampled`` its ``points`` and ``extent`` attributes, for :func:`set_points`."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # USD's default is Catmull-Clark
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(
        np.full(faces.shape[0], 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(
        np.ascontiguousarray(faces.reshape(-1), dtype=np.int32)))
    mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*color)]))
    if sampled:
        mesh.CreatePointsAttr()
        mesh.CreateExtentAttr()
    return mesh


def set_points(mesh: UsdGeom.Mesh, frames: np.ndarray, points: np.ndarray) -> None:
    """Sample a mesh's ``points`` (F, m, 3), as float32, and their extent at ``frames``."""
    if not len(frames):
        return
    points_attr, extent_attr = mesh.GetPointsAttr(), mesh.GetExtentAttr()
    for frame, frame_points in zip(frames, np.asarray(points)):
        time = Usd.TimeCode(float(frame))
        points32 = frame_points.astype(np.float32)       # a frame at a time: no copy of all
        points_attr.Set(Vt.Vec3fArray.FromNumpy(points32), time)
        extent_attr.Set(Vt.Vec3fArray.FromNumpy(np.stack([points32.min(axis=0),
                                                          points32.max(axis=0)])), time)


def see_through(cage: UsdGeom.Mesh) -> None:
    """Draw a cage mesh see-through and from both sides, so the mesh inside stays visible."""
    cage.CreateDisplayOpacityAttr(Vt.FloatArray([CAGE_OPACITY]))
    cage.CreateDoubleSidedAttr(True)


def _identifier(name: str) -> str:
    """``name`` as a USD prim name: letters, digits and ``_``, not starting with a digit."""
    ident = re.sub(r"\W", "_", name, flags=re.ASCII) or "capture"
    return "_" + ident if ident[0].isdigit() else ident
