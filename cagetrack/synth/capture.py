"""Synthetic captures: a known motion seen by a ring of cameras.

Two sources of geometry, one writer:
- :func:`bending_capsule` makes the tiny default capture procedurally (a limb bending
  at a joint), small enough for CI;
- any mesh sequence on disk (for example the MIT crane meshes) through
  :func:`write_capture`, which renders silhouettes and shaded images in every camera.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import yaml

from cagetrack.capture.camera_files import write_cameras_file
from cagetrack.capture.cameras import Camera
from cagetrack.geom.raster import rasterize_silhouette, render_shaded
from cagetrack.io.atomic import write_text
from cagetrack.io.images import write_image
from cagetrack.io.meshio import write_mesh
from cagetrack.io.pointcloud import write_points
from cagetrack.synth.cameras import ring_cameras
from cagetrack.synth.figures import bend, capsule
from cagetrack.synth.points import PointCloudOptions
from cagetrack.synth.ragged import ragged_silhouette
from cagetrack.synth.reconstruction import DEFAULTS, KINDS, reconstruct

# What a tracking capture is tracked from (``write_capture``'s ``track_from``): a
# reconstruction of one of these kinds, or the silhouettes alone.
TRACK_SOURCES = ("points", "silhouettes", "visual-hull", "stereo")


def ring_rig(frames: np.ndarray, *, cameras: int, width: int, height: int,
             up: tuple[float, float, float] = (0.0, 1.0, 0.0), fov_deg: float = 40.0,
             prefix: str = "cam") -> list[Camera]:
    """A ring of cameras that keeps the whole sequence in view in every image.

    Parameters
    ----------
    frames : (F, m, 3) float array, scene units
        All frames (only their bounding box matters).
    cameras, width, height : int, keyword-only
        Number of cameras and image size in pixels.
    up : (3,) floats, keyword-only
        World up axis; the ring is horizontal, slightly above the subject's centre.
    fov_deg : float, keyword-only
        Vertical field of view.
    """
    pts = np.asarray(frames, dtype=np.float64).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = (lo + hi) / 2
    half_fov = np.radians(min(fov_deg, fov_deg * width / height)) / 2
    radius = 1.15 * (np.linalg.norm(hi - lo) / 2) / np.sin(half_fov)
    return ring_cameras(cameras, center=center, radius=radius, height_offset=0.1 * radius,
                        up=up, width=width, height=height, fov_deg=fov_deg, prefix=prefix)


def background_image(width: int, height: int, *, seed: int) -> np.ndarray:
    """A static background, (height, width, 3) uint8: smooth colour blobs.

    Smooth on purpose: per-pixel noise made each 1600×1200 PNG 3 MB and 1 s to write.
    """
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width] / max(width, height)
    img = np.zeros((height, width, 3))
    for _ in range(6):
        cx, cy, s = rng.uniform(0, 1), rng.uniform(0, 0.75), rng.uniform(0.1, 0.4)
        blob = np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / s ** 2)
        img += rng.uniform(0.1, 0.5, 3) * blob[..., None]
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def write_capture(out: str | os.PathLike, *, name: str, frames: list[int],
                  sequence: np.ndarray, faces: np.ndarray, cameras: list[Camera],
                  mesh_sources: list[Path] | None = None, mit_layout: bool = False,
                  images: bool = True, fps: float = 30.0, units: str = "m",
                  track_from: str | None = None, points: PointCloudOptions | None = None,
                  ragged: bool = False, seed: int = 0, progress=None) -> Path:
    """Write a complete capture folder: meshes, cameras, silhouettes, images, manifest.

    By default the meshes are the capture's frames (fit mode). With ``track_from`` the
    capture is one to track: the first frame's mesh is the ``template``, the meshes are
    only its ``ground_truth``, and (but with ``"silhouettes"``) every frame has a
    reconstruction under ``recon/points_NNNN.ply``, a point cloud of the kind
    :func:`cagetrack.synth.reconstruction.reconstruct` makes: ``"points"`` sampled on
    its surface, with normals; ``"visual-hull"`` on the hull carved from the very
    silhouettes written, ``"stereo"`` where two cameras see the surface, both without
    normals.

    Parameters
    ----------
    out : path
        The capture folder to create (must not hold a capture yet).
    name : str, keyword-only
        Capture name (results go to ``results/<name>``).
    frames : list of int, keyword-only
        Frame numbers, consecutive.
    sequence : (F, m, 3) float array, keyword-only
        The meshes' vertices, scene units.
    faces : (f, 3) int array, keyword-only
        Their shared triangles.
    cameras : list of Camera, keyword-only
    mesh_sources : list of Path, keyword-only
        Mesh files to copy as they are (same order as ``frames``); by default the
        meshes are written from ``sequence`` as OBJ.
    mit_layout : bool, keyword-only
        Lay the folder out as the MIT dataset does: ``calibration/Camera{n}.Pmat.cal``
        projection matrices, cameras numbered from 1, ``images/Image{n}_{frame:04d}.png``
        and ``silhouettes/Silhouette{n}_{frame:04d}.png``. Otherwise a ``cameras.yaml``
        with K, R, t and ``{camera}/…`` folders.
    images : bool, keyword-only
        Also render shaded images over a static background (and write the backgrounds).
    track_from : {None, "points", "silhouettes", "visual-hull", "stereo"}, keyword-only
        Write a tracking capture (see above); None: a fit capture.
    points : PointCloudOptions or None, keyword-only
        How the reconstructions are made; None: the kind's
        :data:`cagetrack.synth.reconstruction.DEFAULTS`.
    ragged : bool, keyword-only
        Write silhouettes as a background subtraction cuts them
        (:func:`cagetrack.synth.ragged.ragged_silhouette`); a visual hull is carved from
        those.
    seed : int, keyword-only
        Seed of the reconstructions and the ragged silhouettes; frame f's depend only on
        (seed, f).
    progress : callable(str) or None, keyword-only
        Called with a line of progress after each frame.

    Returns
    -------
    Path of the written ``capture.yaml``.
    """
    out = Path(out)
    if (out / "capture.yaml").exists():
        raise FileExistsError(f"{out / 'capture.yaml'}: a capture is already there")
    if track_from not in (None,) + TRACK_SOURCES:
        raise ValueError(f"track_from must be None or one of {TRACK_SOURCES}, got "
                         f"{track_from!r}")
    seq = np.asarray(sequence, dtype=np.float64)
    names = [str(i + 1) for i in range(len(cameras))] if mit_layout else [c.name for c in cameras]
    meshes = "meshes/mesh_{frame:04d}" + (
        ".obj" if mesh_sources is None else mesh_sources[0].suffix.lower())
    manifest = _manifest(name=name, frames=frames, units=units, fps=fps, meshes=meshes,
                         track_from=track_from)
    if track_from is not None:
        write_mesh(out / manifest["template"], seq[0], faces)
    if track_from in KINDS:
        options = DEFAULTS[track_from] if points is None else points
    manifest.update(_write_calibration(out, cameras, names, mit_layout=mit_layout,
                                       images=images))
    backgrounds = [background_image(c.width, c.height, seed=i) for i, c in enumerate(cameras)]
    if images:
        for n, bg in zip(names, backgrounds):
            write_image(out / manifest["backgrounds"].format(camera=n), bg)
    for k, frame in enumerate(frames):
        mesh_path = out / meshes.format(frame=frame)
        if mesh_sources is None:
            write_mesh(mesh_path, seq[k], faces)
        else:
            mesh_path.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(mesh_sources[k], mesh_path)
        masks = _write_views(out, manifest, frame, seq[k], faces, cameras, names,
                             backgrounds, ragged=ragged, seed=seed)
        if "reconstructions" in manifest:
            cloud, cloud_normals = reconstruct(track_from, seq[k], faces, cameras, masks,
                                               options, np.random.default_rng([seed, frame]))
            write_points(out / manifest["reconstructions"].format(frame=frame), cloud,
                         cloud_normals)
        if progress is not None:
            progress(f"frame {frame} ({k + 1}/{len(frames)}) written")
    path = out / "capture.yaml"
    write_text(path, yaml.safe_dump(manifest, sort_keys=False))
    return path


def _manifest(*, name: str, frames: list[int], units: str, fps: float, meshes: str,
              track_from: str | None) -> dict:
    """The start of a capture's manifest: its name, units, frames, and where its meshes
    (the frames', or the template, ground truth and reconstructions) are."""
    manifest: dict = {"format_version": 1, "name": name, "units": units, "up": "y",
                      "fps": fps, "frames": {"first": frames[0], "last": frames[-1]}}
    if track_from is None:
        manifest["meshes"] = meshes
    else:
        manifest["template"] = "template.obj"
        if track_from in KINDS:
            manifest["reconstructions"] = "recon/points_{frame:04d}.ply"
        manifest["ground_truth"] = meshes
    return manifest


def _write_calibration(out: Path, cameras: list[Camera], names: list[str], *,
                       mit_layout: bool, images: bool) -> dict:
    """Write the cameras' calibration (as :func:`write_capture`'s ``mit_layout`` says) and
    return the manifest's ``cameras``, ``silhouettes`` and (with ``images``) ``images``
    and ``backgrounds`` entries, in that order."""
    if not mit_layout:
        write_cameras_file(out / "cameras.yaml", cameras)
        return {"cameras": {"file": "cameras.yaml"},
                "silhouettes": "{camera}/silhouette_{frame:04d}.png",
                **({"images": "{camera}/image_{frame:04d}.png",
                    "backgrounds": "{camera}/background.png"} if images else {})}
    for cam, n in zip(cameras, names):
        text = "\n".join(" ".join(f"{x:.12g}" for x in row) for row in cam.P) + "\n"
        write_text(out / "calibration" / f"Camera{n}.Pmat.cal", text)
    return {"cameras": {"pmat": "calibration/Camera{camera}.Pmat.cal", "names": names,
                        "width": cameras[0].width, "height": cameras[0].height},
            "silhouettes": "silhouettes/Silhouette{camera}_{frame:04d}.png",
            **({"images": "images/Image{camera}_{frame:04d}.png",
                "backgrounds": "backgrounds/Background{camera}.png"} if images else {})}


def _write_views(out: Path, manifest: dict, frame: int, vertices: np.ndarray,
                 faces: np.ndarray, cameras: list[Camera], names: list[str],
                 backgrounds: list[np.ndarray], *, ragged: bool, seed: int
                 ) -> list[np.ndarray]:
    """Write one frame's silhouette in every camera, and its shaded image when the
    ``manifest`` has images; return the silhouettes, (height, width) bool each.

    ``vertices`` (m, 3) are the frame's, scene units; ``ragged`` and ``seed`` as for
    :func:`write_capture`.
    """
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])   # world frame
    masks = []
    for cam, n, bg in zip(cameras, names, backgrounds):
        uv = cam.project(vertices)
        masks.append(rasterize_silhouette(uv, faces, width=cam.width, height=cam.height))
        if ragged:
            masks[-1] = ragged_silhouette(masks[-1], np.random.default_rng(
                [seed, frame, len(masks)]))
        write_image(out / manifest["silhouettes"].format(camera=n, frame=frame), masks[-1])
        if "images" in manifest:
            shaded = render_shaded(uv, cam.depth(vertices), normals, faces, width=cam.width,
                                   height=cam.height, background=bg,
                                   light_dir=cam.center - vertices.mean(axis=0))
            write_image(out / manifest["images"].format(camera=n, frame=frame), shaded)
    return masks


def default_capture(out: str | os.PathLike, *, name: str = "synthetic", frames: int = 6,
                    cameras: int = 4, width: int = 160, height: int = 120,
                    max_angle_deg: float = 70.0, track_from: str | None = None,
                    points: PointCloudOptions | None = None, ragged: bool = False,
                    seed: int = 0) -> Path:
    """The tiny procedural capture the workflow runs on by default (and CI tests).

    A capsule limb (818 vertices) bending at its middle from 0 to ``max_angle_deg``
    over ``frames`` frames, seen by ``cameras`` cameras of ``width`` × ``height`` pixels.
    ``track_from``, ``points``, ``ragged`` and ``seed`` as for :func:`write_capture`.
    """
    vertices, faces = capsule()
    seq = bend(vertices, np.radians(np.linspace(0.0, max_angle_deg, frames)))
    cams = ring_rig(seq, cameras=cameras, width=width, height=height)
    return write_capture(out, name=name, frames=list(range(frames)), sequence=seq,
                         faces=faces, cameras=cams, fps=10.0, track_from=track_from,
                         points=points, ragged=ragged, seed=seed)

