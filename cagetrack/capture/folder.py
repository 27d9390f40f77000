"""A capture folder: its manifest (``capture.yaml``), frames, cameras and image paths.

The folder is only read, never written. Its layout is documented in the README and
validated against ``schemas/capture.schema.yaml``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import jsonschema
import numpy as np
import yaml

from cagetrack.errors import InputError
from cagetrack.io.schemas import SCHEMA_DIR
from cagetrack.io.meshio import face_lines, read_mesh
from cagetrack.io.yamlio import load_yaml

MANIFEST = "capture.yaml"
# Manifest keys holding one file pattern per frame and/or camera.
FRAME_PATTERNS = ("meshes", "ground_truth", "reconstructions", "images", "silhouettes",
                  "backgrounds")


def validate_yaml(path: Path, schema_name: str) -> dict:
    """Load a YAML file and validate it against ``schemas/<schema_name>``, with defaults.

    Raises
    ------
    InputError
        Naming the file and, for a schema violation, where in the document it is.
    """
    try:
        with open(path, encoding="utf-8") as fh:
            doc = load_yaml(fh)
    except OSError as exc:
        raise InputError(path, f"cannot read ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise InputError(path, f"not valid YAML ({' '.join(str(exc).split())})") from None
    with open(SCHEMA_DIR / schema_name, encoding="utf-8") as fh:
        schema = load_yaml(fh)
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(doc),
                    key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        where = "/".join(str(p) for p in err.absolute_path) or "top level"
        raise InputError(path, f"at {where}: {err.message}")
    return doc


@dataclass(frozen=True)
class Capture:
    """A validated capture folder.

    Attributes
    ----------
    root : Path
        The folder holding ``capture.yaml``.
    manifest : dict
        The validated manifest.
    """

    root: Path
    manifest: dict

    @property
    def name(self) -> str:
        return self.manifest["name"]

    @property
    def fps(self) -> float:
        return float(self.manifest.get("fps", 30))

    @property
    def frames(self) -> list[int]:
        fr = self.manifest["frames"]
        return list(range(fr["first"], fr["last"] + 1, fr.get("step", 1)))

    @property
    def mode(self) -> str:
        """``fit`` (meshes in correspondence with the template) or ``track`` (none)."""
        return "fit" if "meshes" in self.manifest else "track"

    def mesh_path(self, frame: int) -> Path:
        return self.root / self.manifest["meshes"].format(frame=frame)

    @property
    def truth_key(self) -> str | None:
        """The manifest key of meshes in correspondence that scores compare against:
        ``meshes`` in fit mode, ``ground_truth`` (scoring only) in track mode, or None."""
        return next((k for k in ("meshes", "ground_truth") if k in self.manifest), None)

    def truth_path(self, frame: int) -> Path:
        return self.root / self.manifest[self.truth_key].format(frame=frame)

    def reconstruction_path(self, frame: int) -> Path:
        return self.root / self.manifest["reconstructions"].format(frame=frame)

    @property
    def template_path(self) -> Path:
        template = self.manifest.get("template")
        return self.root / template if template else self.mesh_path(self.frames[0])

    @property
    def cage_path(self) -> Path | None:
        cage = self.manifest.get("cage")
        return self.root / cage if cage else None

    def has(self, kind: str) -> bool:
        """Whether the manifest has the key, e.g. ``images`` or ``reconstructions``."""
        return kind in self.manifest

    def image_path(self, kind: str, camera: str, frame: int | None = None) -> Path:
        """Path of an ``images``, ``silhouettes`` or ``backgrounds`` file."""
        return self.root / self.manifest[kind].format(camera=camera, frame=frame)

    def camera_paths(self) -> list[Path]:
        """The calibration files :meth:`load_cameras` reads: the cameras file, or one
        projection matrix per camera name."""
        spec = self.manifest["cameras"]
        if "file" in spec:
            return [self.root / spec["file"]]
        return [self.camera_path(name) for name in spec["names"]]

    def camera_path(self, name: str) -> Path:
        """The file that holds camera ``name``'s calibration: the cameras file, or its
        projection matrix."""
        spec = self.manifest["cameras"]
        if "file" in spec:
            return self.root / spec["file"]
        return self.root / spec["pmat"].format(camera=name)

    @property
    def camera_names_path(self) -> Path:
        """The file that names the cameras: the cameras file, or the manifest."""
        spec = self.manifest["cameras"]
        return self.root / spec["file"] if "file" in spec else self.root / MANIFEST

    def load_cameras(self):
        """The capture's cameras as :class:`cagetrack.capture.cameras.Camera` objects."""
        from cagetrack.capture.camera_files import read_cameras_file, read_pmat
        from cagetrack.capture.cameras import Camera

        spec = self.manifest["cameras"]
        if "file" in spec:
            return read_cameras_file(self.camera_paths()[0])
        cams = []
        for name, path in zip(spec["names"], self.camera_paths()):
            cams.append(Camera.from_projection(read_pmat(path), width=spec["width"],
                                               height=spec["height"], name=str(name),
                                               path=path))
        return cams

    def read_frame(self, frame: int, *, expect_vertices: int) -> np.ndarray:
        """Vertex positions of one frame's mesh (``meshes``), (m, 3) float64, scene units.

        Raises
        ------
        InputError
            If the file is missing or malformed, has NaN coordinates, or its vertex count
            differs from the template's.
        """
        return self._read_corresponding(self.mesh_path(frame), expect_vertices)

    def read_truth(self, frame: int, *, expect_vertices: int) -> np.ndarray:
        """Like :meth:`read_frame`, from the scoring meshes (:attr:`truth_key`)."""
        return self._read_corresponding(self.truth_path(frame), expect_vertices)

    def read_truths(self, frames: list[int], *, expect_vertices: int) -> np.ndarray:
        """:meth:`read_truth` of each of ``frames``: (F, m, 3) float64, scene units.

        A file ending in the first one's face lines is parsed only before them
        (:func:`cagetrack.io.meshio.face_lines`: plain OBJ files sharing their
        triangles); the result is the same.
        """
        out = np.empty((len(frames), expect_vertices, 3))
        known = face_lines(self.truth_path(frames[0])) if len(frames) else None
        for k, frame in enumerate(frames):
            out[k] = self._read_corresponding(self.truth_path(frame), expect_vertices, known)
        return out

    @staticmethod
    def _read_corresponding(path: Path, expect_vertices: int,
                            known_faces: tuple[bytes, np.ndarray] | None = None) -> np.ndarray:
        vertices, _ = read_mesh(path, known_faces=known_faces)
        if vertices.shape[0] != expect_vertices:
            raise InputError(path, f"has {vertices.shape[0]} vertices, the template has "
                                   f"{expect_vertices}: frames must be in full correspondence")
        return vertices


def load_capture(folder: str | os.PathLike) -> Capture:
    """Read and validate ``<folder>/capture.yaml``.

    Checks the schema, the frame range and that every pattern formats; file existence is
    checked by :func:`missing_files`.
    """
    root = Path(folder).resolve()
    path = root / MANIFEST
    if not path.is_file():
        raise InputError(path, "not found: a capture folder needs a capture.yaml manifest")
    doc = validate_yaml(path, "capture.schema.yaml")
    if "meshes" not in doc and "template" not in doc:
        raise InputError(path, "needs meshes (fit mode: frames in correspondence) or a "
                               "template (track mode)")
    if "meshes" not in doc and not ("reconstructions" in doc or "silhouettes" in doc
                                    or {"images", "backgrounds"} <= doc.keys()):
        raise InputError(path, "track mode (no meshes) needs reconstructions, silhouettes, "
                               "or images and backgrounds to track from")
    fr = doc["frames"]
    if fr["last"] < fr["first"]:
        raise InputError(path, f"frames: last ({fr['last']}) is before first ({fr['first']})")
    for key in FRAME_PATTERNS:
        if key in doc:
            try:
                doc[key].format(frame=fr["first"], camera="1")
            except (KeyError, IndexError, ValueError) as exc:
                raise InputError(path, f"{key}: pattern {doc[key]!r} does not format "
                                       f"with {{frame}} and {{camera}} ({exc})") from None
    return Capture(root=root, manifest=doc)


def capture_name(folder: str | os.PathLike) -> str:
    """The validated ``name`` of a capture: results go to ``results/<name>/``."""
    return load_capture(folder).name


def frame_files(capture: Capture, camera_names: list[str], frames: list[int],
                kinds: tuple[str, ...] = FRAME_PATTERNS) -> list[Path]:
    """The files the manifest promises for ``frames``, kind by kind in the order given.

    ``meshes``, ``ground_truth`` and ``reconstructions`` have one file a frame, ``images``
    and ``silhouettes`` one a frame and camera, ``backgrounds`` one a camera (whatever
    the frames); a kind the manifest does not have gives none.
    """
    paths = []
    for kind in kinds:
        if not capture.has(kind):
            continue
        if kind == "backgrounds":
            paths += [capture.image_path(kind, c) for c in camera_names]
        elif kind in ("images", "silhouettes"):
            paths += [capture.image_path(kind, c, f) for f in frames for c in camera_names]
        else:
            paths += [capture.root / capture.manifest[kind].format(frame=f) for f in frames]
    return paths


def missing_files(capture: Capture, camera_names: list[str]) -> list[Path]:
    """Every file the manifest promises that is not there, in a stable order."""
    wanted = [capture.template_path]
    wanted += frame_files(capture, camera_names, capture.frames,
                          ("meshes", "ground_truth", "reconstructions"))
    if capture.cage_path is not None:
        wanted.append(capture.cage_path)
    wanted += frame_files(capture, camera_names, capture.frames,
                          ("images", "silhouettes", "backgrounds"))
    return [p for p in dict.fromkeys(wanted) if not p.is_file()]
