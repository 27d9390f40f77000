"""The cage animation as a UsdSkel rig: one joint per cage vertex, moved by translation.

The layout (``schemas/usd_rig.yaml``): a SkelRoot named after the capture (the default
prim) holding a ``Skeleton`` of one root joint per cage vertex (``cage_000``, ...; bind
and rest transforms the rest cage's positions), its ``Motion`` (a SkelAnimation with
the joints' translations at every frame, identity rotations, unit scales), the ``Mesh``
(the template at the rest cage, skinned with ``k`` weights per vertex) and the ``Cage``
(each cage vertex bound to its own joint with weight one). Linear blend skinning with
identity rotations moves a vertex to ``sum_j w_j c_j``: the frame's mesh. Time codes,
frame rate, up axis and units as in the point cache (:mod:`cagetrack.export.usd`).
"""

from __future__ import annotations

import os

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

from cagetrack.export.usd import (CAGE_COLOR, MESH_COLOR, checked_mesh, checked_scene,
                                  define_mesh, new_stage, see_through)
from cagetrack.io.atomic import atomic_path
from cagetrack.rig.skin import skinned_positions

FORMAT = "cagetrack_usd_rig"
FORMAT_VERSION = 1


def joint_names(n: int) -> list[str]:
    """The joint (and bone) name of each of ``n`` cage vertices: ``cage_000``, ..."""
    width = max(3, len(str(n - 1)))
    return [f"cage_{j:0{width}d}" for j in range(n)]


def write_usd_rig(path: str | os.PathLike, *, name: str, frames: np.ndarray, fps: float,
                  rest_cage: np.ndarray, cages: np.ndarray, cage_faces: np.ndarray,
                  indices: np.ndarray, skin: np.ndarray, mesh_faces: np.ndarray,
                  up: str = "y", units: str = "m") -> None:
    """Write the rig as a USD file atomically (text for ``.usda``, else binary crate).

    Parameters
    ----------
    path : str or os.PathLike
    name : str
        Capture name; the root prim's name (made a valid USD identifier).
    frames : (F,) int
        Frame numbers, increasing: the time codes.
    fps : float
        Frames per second, > 0.
    rest_cage : (n, 3) float, scene units
        The cage the mesh is bound at.
    cages : (F, n, 3) float, scene units
        The cage of every frame: the joints' positions.
    cage_faces : (c, 3) int
    indices, skin : (m, k)
        The mesh's skin: cage vertex and weight of each influence
        (:func:`cagetrack.rig.skin.skin_weights`); weights >= 0, rows summing to one.
    mesh_faces : (f, 3) int
    up, units : str
        As for :func:`cagetrack.export.usd.write_usd`.

    Raises
    ------
    ValueError
        For inconsistent shapes, non-increasing frames, a bad ``fps``, ``up`` or ``units``.
    """
    frames, rest_cage, cages, cage_faces, indices, skin, bind, mesh_faces = checked_rig(
        frames, fps, up, units, rest_cage, cages, cage_faces, indices, skin, mesh_faces)
    n = rest_cage.shape[0]
    with atomic_path(path) as tmp:
        stage, root = new_stage(tmp, name=name, frames=frames, fps=fps, up=up, units=units,
                                fmt=FORMAT, version=FORMAT_VERSION, root_type=UsdSkel.Root)
        base = root.GetPath()
        joints = Vt.TokenArray(joint_names(n))
        skeleton = UsdSkel.Skeleton.Define(stage, base.AppendChild("Skeleton"))
        skeleton.CreateJointsAttr(joints)
        rest = _translations(rest_cage)
        skeleton.CreateBindTransformsAttr(rest)
        skeleton.CreateRestTransformsAttr(rest)
        motion = UsdSkel.Animation.Define(stage, base.AppendChild("Motion"))
        motion.CreateJointsAttr(joints)
        motion.CreateRotationsAttr(Vt.QuatfArray([Gf.Quatf(1.0)] * n))
        motion.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * n))
        translations = motion.CreateTranslationsAttr()
        for k, frame in enumerate(frames):
            translations.Set(Vt.Vec3fArray.FromNumpy(cages[k].astype(np.float32)),
                             Usd.TimeCode(float(frame)))
        UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets(
            [motion.GetPath()])
        mesh = define_mesh(stage, base.AppendChild("Mesh"), mesh_faces, MESH_COLOR)
        _bind(mesh, skeleton, bind[0], indices, skin)
        cage = define_mesh(stage, base.AppendChild("Cage"), cage_faces, CAGE_COLOR)
        see_through(cage)
        _bind(cage, skeleton, rest_cage, np.arange(n)[:, None], np.ones((n, 1)))
        stage.GetRootLayer().Save()
        del stage  # release the layer before the file is renamed


def read_usd_rig(path: str | os.PathLike) -> dict:
    """The frames of a rig file as UsdSkel's own skinning computes them.

    Returns
    -------
    dict
        ``frames`` (F,) int64 (the time codes with joint translations), ``mesh`` (F, m, 3)
        and ``cage`` (F, n, 3) float64, the skinned points in the file's (scene) units and
        axes, before any root transform; ``fps`` (float), ``weights`` (influences per
        vertex) and the layer's ``customLayerData`` as ``metadata``.
    """
    rig = UsdRig(path)
    return {**rig.info, **rig.skinned(slice(None))}


class UsdRig:
    """A rig file opened once and skinned by UsdSkel a block of frames at a time
    (:func:`read_usd_rig` skins them all).

    Attributes
    ----------
    info : dict
        ``frames``, ``fps``, ``metadata`` and ``weights``, as :func:`read_usd_rig` gives
        them.
    held_per_vertex : int
        1: UsdSkel skins a frame at a time, and b frames are (b, m, 3) float64.
    """

    held_per_vertex = 1

    def __init__(self, path: str | os.PathLike):
        self._path = path
        self._stage = stage = Usd.Stage.Open(str(path))
        root = stage.GetDefaultPrim()
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
        self._query = cache.GetSkelQuery(UsdSkel.Skeleton(root.GetChild("Skeleton")))
        motion = UsdSkel.Animation(root.GetChild("Motion"))
        frames = np.array(motion.GetTranslationsAttr().GetTimeSamples(), dtype=np.float64)
        self._frames = frames
        self._parts = {}
        for part in ("Mesh", "Cage"):
            prim = root.GetChild(part)
            self._parts[part] = (cache.GetSkinningQuery(prim),
                                 UsdGeom.Mesh(prim).GetPointsAttr().Get())
        self._cache = cache      # the queries are the cache's
        self.info = {"frames": frames.astype(np.int64), "fps": stage.GetTimeCodesPerSecond(),
                     "metadata": dict(stage.GetRootLayer().customLayerData),
                     "weights": self._parts["Mesh"][0].GetNumInfluencesPerComponent()}

    def skinned(self, frames: slice) -> dict:
        """``mesh`` (b, m, 3) and ``cage`` (b, n, 3) float64 at the frames ``frames`` (a
        slice of :attr:`info`'s)."""
        out = {}
        for part, (skinning, rest_points) in self._parts.items():
            frames_points = []
            for frame in self._frames[frames]:
                time = Usd.TimeCode(float(frame))
                xforms = self._query.ComputeSkinningTransforms(time)
                points = Vt.Vec3fArray(rest_points)
                if not skinning.ComputeSkinnedPoints(xforms, points, time):
                    raise ValueError(f"{self._path}: UsdSkel could not skin {part} at "
                                     f"frame {frame}")
                frames_points.append(np.array(points, dtype=np.float64))
            out[part.lower()] = np.stack(frames_points)
        return out


def checked_rig(frames, fps, up, units, rest_cage, cages, cage_faces, indices, skin,
                mesh_faces) -> tuple:
    """A rig writer's arguments (as :func:`write_usd_rig`'s) checked and converted.

    Returns
    -------
    frames, rest_cage (n, 3) float64, cages (F, n, 3), cage_faces, indices (m, k), skin
    (m, k) float64, bind (1, m, 3) the mesh skinned at the rest cage, mesh_faces.

    Raises
    ------
    ValueError
        For inconsistent shapes, non-increasing frames, a bad ``fps``, ``up`` or ``units``,
        skin indices outside the cage, negative weights or rows not summing to one.
    """
    frames = checked_scene(frames, fps, up, units)
    rest_cage = np.asarray(rest_cage, dtype=np.float64)
    n = rest_cage.shape[0]
    cages, cage_faces = checked_mesh("cage", cages, cage_faces, frames.size)
    if rest_cage.shape != (n, 3) or cages.shape[1] != n:
        raise ValueError(f"rest_cage {rest_cage.shape} and cages {cages.shape} must both "
                         f"have n vertices")
    indices = np.asarray(indices)
    skin = np.asarray(skin, dtype=np.float64)
    if indices.ndim != 2 or indices.shape != skin.shape or indices.dtype.kind not in "iu":
        raise ValueError(f"indices and skin must be (m, k), integer and float, got "
                         f"{indices.shape} {indices.dtype} and {skin.shape}")
    if indices.size and (indices.min() < 0 or indices.max() >= n):
        raise ValueError(f"skin indices outside 0..{n - 1}")
    if (skin < 0).any() or np.abs(skin.sum(axis=1) - 1.0).max(initial=0.0) > 1e-6:
        raise ValueError("skin weights must be >= 0 with rows summing to one")
    bind, mesh_faces = checked_mesh(
        "mesh", skinned_positions(indices, skin, rest_cage[None]), mesh_faces, 1)
    return frames, rest_cage, cages, cage_faces, indices, skin, bind, mesh_faces


def _translations(points: np.ndarray) -> Vt.Matrix4dArray:
    """One translation matrix per point (USD's row-vector convention: last row)."""
    m = np.tile(np.eye(4), (points.shape[0], 1, 1))
    m[:, 3, :3] = points
    return Vt.Matrix4dArray.FromNumpy(m)


def _bind(mesh: UsdGeom.Mesh, skeleton: UsdSkel.Skeleton, points: np.ndarray,
          indices: np.ndarray, skin: np.ndarray) -> None:
    """Give ``mesh`` its bind-pose points and skin it to ``skeleton``."""
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(
        np.stack([points.min(axis=0), points.max(axis=0)]).astype(np.float32)))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    k = indices.shape[1]
    binding.CreateJointIndicesPrimvar(False, k).Set(Vt.IntArray.FromNumpy(
        np.ascontiguousarray(indices, dtype=np.int32).reshape(-1)))
    binding.CreateJointWeightsPrimvar(False, k).Set(Vt.FloatArray.FromNumpy(
        np.ascontiguousarray(skin, dtype=np.float32).reshape(-1)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
