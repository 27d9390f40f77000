"""The catalogue of bad inputs and faults (docs/errors.md): how each is made, and the
line the user sees on the terminal. Shared by tests/test_catalogue.py and the doc."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml


@dataclass
class Row:
    """One catalogue entry.

    ``breaks`` changes a copy of the synthetic capture (``cap``, a Path) and returns extra
    ``--config`` items; ``message`` is the terminal line with ``<capture>`` for the
    capture folder's absolute path; ``until`` stops the workflow early when the row is
    about a stage that comes later (no point running the rest). ``track_from`` makes the
    synthetic capture a track capture (``default_capture``'s argument). A row that
    ``warns`` is not a failure: the run goes on and ``message`` is a line of the log of
    stage ``until``.
    """

    key: str
    what: str
    breaks: object
    message: str
    until: str | None = None
    config: list[str] = field(default_factory=list)
    track_from: str | None = None
    warns: bool = False


def _manifest(cap: Path) -> dict:
    return yaml.safe_load((cap / "capture.yaml").read_text())


def _set(cap: Path, **changes) -> None:
    doc = _manifest(cap)
    for key, value in changes.items():
        if value is None:
            doc.pop(key, None)
        else:
            doc[key] = value
    (cap / "capture.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))


def _edit_lines(path: Path, edit) -> None:
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(edit(lines)))


def _cameras(cap: Path, edit) -> None:
    doc = yaml.safe_load((cap / "cameras.yaml").read_text())
    edit(doc["cameras"])
    (cap / "cameras.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))


def _nan_vertex(lines):
    i = next(k for k, line in enumerate(lines) if line.startswith("v "))
    lines[i + 5] = "v nan 0 0\n"
    return lines


def _drop_vertex(lines):
    last = max(k for k, line in enumerate(lines) if line.startswith("v "))
    faces = [line for line in lines if line.startswith("f ")]
    keep = [line for line in lines if not line.startswith(("v ", "f "))]
    verts = [line for k, line in enumerate(lines) if line.startswith("v ") and k != last]
    n = len(verts)
    faces = [f for f in faces if all(int(t.split("/")[0]) <= n for t in f.split()[1:])]
    return keep + verts + faces


def _swap_face(lines):
    i = next(k for k, line in enumerate(lines) if line.startswith("f "))
    a, b, c = lines[i].split()[1:]
    lines[i] = f"f {a} {c} {b}\n"
    return lines


def _double_vertex(lines):
    """Vertex 2 once more, with a sliver face on the copy."""
    points = [line for line in lines if line.startswith("v ")]
    return lines + [points[1], f"f 2 {len(points) + 1} 3\n"]


def _each_frame(cap: Path, edit) -> None:
    for path in sorted((cap / "meshes").glob("mesh_*.obj")):
        _edit_lines(path, edit)


def _no_points(path: Path) -> None:
    from cagetrack.io.pointcloud import write_points

    write_points(path, np.zeros((0, 3)), None)


def _truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _resize_png(path: Path) -> None:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(path), img[::2, ::2])


def _own_cage(cap: Path, scale: float, drop_face: bool) -> None:
    """Give the capture a cage: the template scaled about its centre, maybe with a hole."""
    from cagetrack.io.meshio import read_mesh, write_mesh

    v, f = read_mesh(cap / "meshes" / "mesh_0000.obj")
    centre = v.mean(axis=0)
    write_mesh(cap / "cage.obj", centre + scale * (v - centre), f[1:] if drop_face else f)
    _set(cap, cage="cage.obj")


SIL3 = "cam1/silhouette_0003.png"

ROWS = [
    # The manifest
    Row("no-manifest", "capture folder without capture.yaml",
        lambda cap: (cap / "capture.yaml").unlink(),
        "error: <capture>/capture.yaml: not found: a capture folder needs a capture.yaml "
        "manifest"),
    Row("not-a-folder", "capture= names a folder that does not exist",
        lambda cap: shutil.rmtree(cap),
        "error: <capture>/capture.yaml: not found: a capture folder needs a capture.yaml "
        "manifest"),
    Row("yaml-syntax", "capture.yaml is not YAML",
        lambda cap: (cap / "capture.yaml").write_text("name: [unclosed\n"),
        "error: <capture>/capture.yaml: not valid YAML (while parsing a flow sequence in "
        "\"<capture>/capture.yaml\", line 1, column 7 expected ',' or ']', but got "
        "'<stream end>' in \"<capture>/capture.yaml\", line 2, column 1)"),
    Row("yaml-tag", "a Python object tag in capture.yaml (refused by safe loading)",
        lambda cap: (cap / "capture.yaml").write_text(
            "!!python/object/apply:os.system [\"true\"]\n"),
        "error: <capture>/capture.yaml: not valid YAML (could not determine a constructor "
        "for the tag 'tag:yaml.org,2002:python/object/apply:os.system' in "
        "\"<capture>/capture.yaml\", line 1, column 1)"),
    Row("unknown-key", "an unknown key in capture.yaml",
        lambda cap: _set(cap, colour="red"),
        "error: <capture>/capture.yaml: at top level: Additional properties are not allowed "
        "('colour' was unexpected)"),
    Row("missing-key", "capture.yaml without frames",
        lambda cap: _set(cap, frames=None),
        "error: <capture>/capture.yaml: at top level: 'frames' is a required property"),
    Row("unsafe-name", "name: ../../outside (would write outside results/)",
        lambda cap: _set(cap, name="../../outside"),
        "error: <capture>/capture.yaml: at name: '../../outside' does not match "
        "'^[A-Za-z0-9][A-Za-z0-9_.-]*$'"),
    Row("frames-backwards", "frames: last before first",
        lambda cap: _set(cap, frames={"first": 5, "last": 2}),
        "error: <capture>/capture.yaml: frames: last (2) is before first (5)"),
    Row("bad-pattern", "a file pattern with an unknown field",
        lambda cap: _set(cap, meshes="meshes/mesh_{frames:04d}.obj"),
        "error: <capture>/capture.yaml: meshes: pattern 'meshes/mesh_{frames:04d}.obj' does "
        "not format with {frame} and {camera} ('frames')"),
    Row("absolute-path", "an absolute path in capture.yaml",
        lambda cap: _set(cap, meshes="/tmp/meshes/mesh_{frame:04d}.obj"),
        "error: <capture>/capture.yaml: meshes: '/tmp/meshes/mesh_{frame:04d}.obj' leaves "
        "the capture folder (paths are relative to it and stay inside)"),
    Row("escaping-path", "a path that leaves the capture folder with ..",
        lambda cap: _set(cap, silhouettes="../elsewhere/{camera}/silhouette_{frame:04d}.png"),
        "error: <capture>/capture.yaml: silhouettes: "
        "'../elsewhere/{camera}/silhouette_{frame:04d}.png' leaves the capture folder "
        "(paths are relative to it and stay inside)"),
    Row("no-observations", "no meshes (track mode) and nothing to track from",
        lambda cap: _set(cap, meshes=None, template="meshes/mesh_0000.obj",
                         silhouettes=None, images=None),
        "error: <capture>/capture.yaml: track mode (no meshes) needs reconstructions, "
        "silhouettes, or images and backgrounds to track from"),
    # Cameras
    Row("camera-name", "a camera name that is not safe in file names",
        lambda cap: _cameras(cap, lambda cams: cams[1].update(name="../cam1")),
        "error: <capture>/cameras.yaml: camera name '../cam1' is not safe in file names "
        "(letters, digits, _ . - only, not starting with . or -)"),
    Row("camera-duplicate", "two cameras with the same name",
        lambda cap: _cameras(cap, lambda cams: cams[1].update(name="cam0")),
        "error: <capture>/cameras.yaml: duplicate camera name 'cam0'"),
    Row("camera-singular-K", "a camera with a singular K",
        lambda cap: _cameras(cap, lambda cams: cams[2].update(K=[[0, 0, 0], [0, 1, 0],
                                                                 [0, 0, 1]])),
        "error: <capture>/cameras.yaml: $.cameras[2]: camera 'cam2': K must be upper "
        "triangular with K[2] = (0, 0, 1) and positive focal lengths, got [[0.0, 0.0, 0.0], "
        "[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
    Row("camera-behind", "a camera looking away from the subject",
        lambda cap: _cameras(cap, lambda cams: cams[0].update(
            R=[[-v for v in row] for row in cams[0]["R"][:2]] + [cams[0]["R"][2]],
            t=[-cams[0]["t"][0], -cams[0]["t"][1], -cams[0]["t"][2]])),
        "error: <capture>/cameras.yaml: camera 'cam0' has 818 of 818 points behind it "
        "(depth <= 0): it looks away from the subject"),
    Row("cameras-missing-key", "a camera without its image size",
        lambda cap: _cameras(cap, lambda cams: cams[0].pop("width")),
        "error: <capture>/cameras.yaml: $.cameras[0]: 'width' is a required property"),
    # Frames
    Row("missing-frame", "a frame's mesh is missing",
        lambda cap: (cap / "meshes" / "mesh_0003.obj").unlink(),
        "error: <capture>: 1 files are missing: meshes/mesh_0003.obj"),
    Row("nan-frame", "a NaN coordinate in frame 3",
        lambda cap: _edit_lines(cap / "meshes" / "mesh_0003.obj", _nan_vertex),
        "error: <capture>/meshes/mesh_0003.obj: 1 vertices have NaN or infinite coordinates "
        "(first: vertex 5)"),
    Row("vertex-count", "frame 3 has one vertex less than the template",
        lambda cap: _edit_lines(cap / "meshes" / "mesh_0003.obj", _drop_vertex),
        "error: <capture>/meshes/mesh_0003.obj: has 817 vertices, the template has 818: "
        "frames must be in full correspondence"),
    Row("truth-vertex-count", "a track capture's ground truth: frame 3 has one vertex less",
        lambda cap: (_set(cap, meshes=None, template="meshes/mesh_0000.obj",
                          ground_truth="meshes/mesh_{frame:04d}.obj"),
                     _edit_lines(cap / "meshes" / "mesh_0003.obj", _drop_vertex)),
        "error: <capture>/meshes/mesh_0003.obj: has 817 vertices, the template has 818: "
        "frames must be in full correspondence", until="check_truth"),
    Row("faces-differ", "frame 3's triangles differ from the template's",
        lambda cap: _edit_lines(cap / "meshes" / "mesh_0003.obj", _swap_face),
        "error: <capture>/meshes/mesh_0003.obj: its triangles differ from the template's: "
        "frames must share the template's connectivity"),
    Row("truncated-obj", "frame 3's OBJ is cut in the middle of a line",
        lambda cap: _truncate(cap / "meshes" / "mesh_0003.obj", 0.5003),
        "error: <capture>/meshes/mesh_0003.obj: malformed OBJ file (line 588: a vertex "
        "with fewer than 3 coordinates)"),
    Row("empty-obj", "frame 3's file is empty",
        lambda cap: (cap / "meshes" / "mesh_0003.obj").write_text(""),
        "error: <capture>/meshes/mesh_0003.obj: mesh has no vertices"),
    Row("zero-length-edge", "frames with a vertex twice (a zero-length edge), as real "
        "meshes have",
        lambda cap: _each_frame(cap, _double_vertex),
        "zero-length edges: the template has 1, 6 of 6 meshes have some (up to 1); the "
        "scores leave them out of the edge-length variation", until="check_capture",
        warns=True),
    Row("frame-step", "frames with a step (first 0, last 5, step 2) run end to end",
        lambda cap: _set(cap, frames={"first": 0, "last": 5, "step": 2}),
        None),
    Row("cage-open", "the capture's own cage has a hole",
        lambda cap: _own_cage(cap, 1.3, drop_face=True),
        "error: <capture>/cage.obj: cage is not closed: 3 boundary edges (edges with a "
        "single face)", until="prepare_cage"),
    Row("cage-inside", "the capture's own cage does not enclose the template",
        lambda cap: _own_cage(cap, 0.8, drop_face=False),
        "error: <capture>/cage.obj: 818 of 818 model vertices are outside the cage (x "
        "[-0.62, 0.62], y [-0.12, 0.12], z [-0.12, 0.12]; worst: vertex 816 at (-0.62, 0, 0), "
        "0.124 outside)", until="prepare_cage"),
    # Reconstructions (track mode)
    Row("recon-truncated", "frame 3's point cloud is cut short",
        lambda cap: _truncate(cap / "recon" / "points_0003.ply"),
        "error: <capture>/recon/points_0003.ply: malformed PLY point cloud (element "
        "'vertex': row 9996: early end-of-file)", track_from="points"),
    Row("recon-no-points", "frame 3's point cloud has no points",
        lambda cap: _no_points(cap / "recon" / "points_0003.ply"),
        "error: <capture>/recon/points_0003.ply: point cloud has no points",
        track_from="points"),
    # Images
    Row("missing-silhouette", "a silhouette is missing",
        lambda cap: (cap / SIL3).unlink(),
        f"error: <capture>: 1 files are missing: {SIL3}"),
    Row("silhouette-size", "a silhouette of the wrong size",
        lambda cap: _resize_png(cap / SIL3),
        f"error: <capture>/{SIL3}: image is 80x60, expected 160x120"),
    Row("silhouette-truncated", "a truncated silhouette PNG",
        lambda cap: _truncate(cap / SIL3),
        f"error: <capture>/{SIL3}: PNG file is truncated or damaged"),
    Row("silhouette-not-image", "a silhouette that is not an image",
        lambda cap: (cap / SIL3).write_text("not an image\n"),
        f"error: <capture>/{SIL3}: cannot read image (Not a PNG file)"),
    Row("background-size", "a background of the wrong size",
        lambda cap: _resize_png(cap / "cam2" / "background.png"),
        "error: <capture>/cam2/background.png: image is 80x60, expected 160x120"),
    # Settings
    Row("setting-unknown", "an unknown setting",
        lambda cap: ["colour=red"],
        "error: setting colour: unknown setting (the settings are the keys of "
        "config/config.yaml)"),
    Row("setting-unknown-in-block", "an unknown key in a block of settings",
        lambda cap: ["track={loss: 2}"],
        "error: setting track.loss: unknown setting (the settings are the keys of "
        "config/config.yaml)"),
    Row("setting-moved", "a flat key of earlier versions",
        lambda cap: ["track_loss_factor=2"],
        "error: setting track_loss_factor: moved to track.loss_factor (see "
        "config/config.yaml)"),
    Row("setting-choice", "a setting outside its choices",
        lambda cap: ["rig={coordinates: barycentric}"],
        "error: setting rig.coordinates: got 'barycentric'; allowed: one of harmonic, "
        "mean_value"),
    Row("setting-range", "a setting out of range",
        lambda cap: ["frames_per_job=0"],
        "error: setting frames_per_job: got 0; allowed: an integer >= 1"),
    Row("setting-type", "a setting of the wrong type",
        lambda cap: ["fit={laplacian_weight: heavy}"],
        "error: setting fit.laplacian_weight: got 'heavy'; allowed: a number >= 0 or "
        "'auto'"),
    Row("accuracy-curve-track", "report.accuracy_curve asked of a capture to track",
        lambda cap: ["report={accuracy_curve: true}"],
        "error: setting report.accuracy_curve: needs meshes in correspondence with the "
        "template (fit mode); <capture> is a capture to track", track_from="points"),
    Row("constraints-missing", "fit.constraints_file names a file that does not exist",
        lambda cap: [f"fit={{constraints_file: {cap}/no_such_list.txt}}"],
        "error: setting fit.constraints_file: <capture>/no_such_list.txt: not found"),
    Row("constraints-range",
        "fit.constraints_file lists a vertex the template does not have",
        lambda cap: ((cap / "constraints.txt").write_text("0 5 99999\n"),
                     [f"fit={{constraints_file: {cap}/constraints.txt}}"])[1],
        "error: <capture>/constraints.txt: constraint indices must be in 0..817, got "
        "0..99999", until="plan_fit"),
]


def markdown() -> str:
    """The catalogue as the table of docs/errors.md."""
    rows = ["| key | bad input | what the terminal shows |", "|---|---|---|"]
    for row in ROWS:
        shown = (f"`{row.message}`" if row.message and not row.warns else
                 f"runs on; `logs/<name>/{row.until}.log` says `{row.message}`" if row.message
                 else "runs to the end (frames 0, 2, 4)")
        rows.append(f"| `{row.key}` | {row.what} | {shown.replace('|', chr(92) + '|')} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
