# Shared by every file of the workflow. The validated config, where the capture is and
# where outputs go, and the helpers that turn the capture's frames into chunks.

import functools
import json
import re
import shlex
import sys
from pathlib import Path

from snakemake.exceptions import IncompleteCheckpointException
from snakemake.utils import validate

from cagetrack.cage.motion import motion_frames
from cagetrack.capture.frames import chunked, evenly_spaced, format_frames
from cagetrack.capture.folder import MANIFEST, frame_files, load_capture
from cagetrack import resources as costs
from cagetrack.errors import InputError
from cagetrack.io.meshio import read_mesh
from cagetrack.settings import check_config

try:
    check_config(config)
except InputError as exc:
    sys.exit(f"error: {exc}")
# Fills in the defaults of keys the config leaves out, inside the blocks too.
validate(config, Path(workflow.basedir) / "schemas" / "config.schema.yaml")
CONSTRAINTS = config["fit"]["constraints_file"]
if CONSTRAINTS and not Path(CONSTRAINTS).is_file():
    sys.exit(f"error: setting fit.constraints_file: {CONSTRAINTS}: not found")

SYNTHETIC = config["capture"] == "synthetic"
if SYNTHETIC:
    NAME, MODE = "synthetic", "fit"
    CAPTURE_DIR = f"results/{NAME}/capture"
else:
    CAPTURE_DIR = str(Path(config["capture"]).resolve())
    try:
        _capture = load_capture(CAPTURE_DIR)
    except InputError as exc:
        sys.exit(f"error: {exc}")
    # fit: meshes in correspondence; track: the cage estimated from the observations.
    NAME, MODE = _capture.name, _capture.mode

OUT = f"results/{NAME}"
LOGS = f"logs/{NAME}"
BENCH = f"benchmarks/{NAME}"
# Every chunk's cages, fitted (fit/) or tracked (track/): what regenerate and export read.
CAGES = f"{OUT}/{MODE}/cages_{{chunk}}.h5"

# Only harmonic coordinates need the tets.
HARMONIC = config["rig"]["coordinates"] == "harmonic"
# The paper's Fig. 5 (fit mode, setting report.accuracy_curve): the report shows it.
ACCURACY = f"{OUT}/fit/accuracy_curve.json"
WANT_ACCURACY = config["report"]["accuracy_curve"]
if WANT_ACCURACY and MODE != "fit":
    sys.exit(
        f"error: setting report.accuracy_curve: needs meshes in correspondence with "
        f"the template (fit mode); {CAPTURE_DIR} is a capture to track"
    )


def rebind_table():
    """{name: path} of the rebind.meshes setting: each a file inside the capture folder,
    named by its file name without the extension (unique)."""
    table = {}
    for entry in config["rebind"]["meshes"]:
        where = f"error: setting rebind.meshes: {entry}"
        if SYNTHETIC:
            sys.exit(f"{where}: needs a capture folder (capture=PATH)")
        path = (Path(CAPTURE_DIR) / entry).resolve()
        if not path.is_relative_to(CAPTURE_DIR):
            sys.exit(f"{where}: is outside the capture folder {CAPTURE_DIR}")
        if not path.is_file():
            sys.exit(f"{where}: not found in the capture folder {CAPTURE_DIR}")
        if not re.fullmatch(r"[\w.-]+", path.stem):
            sys.exit(f"{where}: its name {path.stem!r} is not letters, digits, _ . -")
        if path.stem in table:
            sys.exit(f"{where}: another mesh has the name {path.stem!r}")
        table[path.stem] = str(path)
    return table


REBIND = rebind_table()


@functools.cache
def rebind_vertices(name):
    """Vertices of the rebind mesh ``name``."""
    return read_mesh(REBIND[name])[0].shape[0]


def capture_info():
    """capture.json of the check stage (a checkpoint: its frames shape the DAG)."""
    with open(checkpoints.check_capture.get().output[0]) as fh:
        return json.load(fh)


def chunk_table():
    """{chunk name: frames}: runs of frames_per_job frames, named FIRST-LAST (4 digits)."""
    runs = chunked(capture_info()["frames"], config["frames_per_job"])
    return {f"{run[0]:04d}-{run[-1]:04d}": run for run in runs}


def chunks():
    return list(chunk_table())


def chunk_frames(wildcards):
    """The chunk's frames as a stage argument: a chunk carries its own list, so steps
    and gaps in the capture's frame numbers survive."""
    return format_frames(chunk_table()[wildcards.chunk])


def chunk_overlay_frames(chunk):
    """The chunk's share of the evenly spaced overlay frames."""
    count = config["score"]["overlay_frames"]
    picked = set(evenly_spaced(capture_info()["frames"], count)) if count else set()
    return [f for f in chunk_table()[chunk] if f in picked]


def overlay_frames(wildcards):
    """The chunk's share of the overlay frames as a stage argument."""
    return ",".join(str(f) for f in chunk_overlay_frames(wildcards.chunk))


def stage(name):
    """Command line of a stage script: run by the interpreter that runs Snakemake, from
    this repository, so the workflow works from any --directory without an active venv.
    """
    return f"{sys.executable} {Path(workflow.basedir) / 'stages' / name}.py"


def stage_settings(block):
    """The config's ``block`` as its stage's --settings argument: JSON, quoted for the
    shell, its keys sorted (the same settings give the same params, whatever the order
    Snakemake merged them in)."""
    return shlex.quote(json.dumps(config[block], sort_keys=True))


def per_chunk(pattern):
    return lambda wildcards: expand(pattern, chunk=chunks())


# The capture's files are the inputs of the jobs that read them, so that editing one
# frame's file reruns the jobs that read it and what depends on them, and nothing else
# (tests/test_honest_inputs.py). capture.json is every job's input too, but ancient():
# the check reads every file, so it is rewritten whenever one changes; what it says
# comes from capture.yaml (in every job's inputs), the template and the cameras (in the
# inputs of the jobs that read them, or upstream of them through the cage) and the
# frames' sizes (the report, which reruns whenever a chunk does).


@functools.cache
def opened_capture(root):
    """The capture at ``root`` and its cameras, read once per Snakemake process."""
    capture = load_capture(root)
    return capture, capture.load_cameras()


def capture_json():
    return ancient(rules.check_capture.output[0])


def truth_checked(wildcards):
    """A track capture's checked ground truth (check_truth), for the jobs that read it."""
    track_truth = MODE == "track" and capture_info()["ground_truth"]
    return [f"{OUT}/ground_truth.h5"] if track_truth else []


def capture_files(
    frames=(), kinds=(), *, template=False, calibration=False, cameras=None
):
    """The capture's files a job reads: the manifest, the template and the calibration
    files if asked, and the files of ``kinds`` for ``frames`` (see
    cagetrack.capture.folder.frame_files) in ``cameras`` (names, default all)."""
    capture, cams = opened_capture(capture_info()["root"])
    names = [c.name for c in cams]
    paths = [capture.root / MANIFEST]
    paths += [capture.template_path] if template else []
    paths += capture.camera_paths() if calibration else []
    paths += frame_files(
        capture, names if cameras is None else cameras, list(frames), kinds
    )
    return [str(p) for p in dict.fromkeys(paths)]


def cage_sources(wildcards):
    """What prepare_cage reads: the template, and the capture's cage or the frames a
    cage is built from."""
    capture, _ = opened_capture(capture_info()["root"])
    if capture.cage_path is not None:
        return capture_files(template=True) + [str(capture.cage_path)]
    if capture.mode == "track":  # built around the template alone
        return capture_files(template=True)
    picks = [capture.frames[i] for i in motion_frames(len(capture.frames))]
    return capture_files(picks, ("meshes",), template=True)


def calibration_sources(wildcards):
    """What plan_fit reads: the frames the automatic Laplacian weight is chosen on, and
    the adaptive constraints are placed on."""
    fit = config["fit"]
    if fit["laplacian_weight"] != "auto" and fit["constraint_strategy"] != "adaptive":
        return capture_files()
    frames = evenly_spaced(capture_info()["frames"], fit["calibration_frames"])
    return capture_files(frames, ("meshes",))


def accuracy_frames():
    """The frames accuracy_curve measures: report.accuracy_frames, evenly spaced."""
    return evenly_spaced(capture_info()["frames"], config["report"]["accuracy_frames"])


def accuracy_sources(wildcards):
    """What accuracy_curve reads: the meshes of the frames it measures, and plan_fit's
    calibration frames."""
    meshes = capture_files(accuracy_frames(), ("meshes",))
    return list(dict.fromkeys(meshes + calibration_sources(wildcards)))


def score_sources(wildcards):
    """What score reads for a chunk: the true meshes, the observed silhouettes (or the
    images and backgrounds they are cut from), and the images its overlays are drawn on.
    """
    capture, _ = opened_capture(capture_info()["root"])
    frames = chunk_table()[wildcards.chunk]
    observed = (
        ("silhouettes",) if capture.has("silhouettes") else ("images", "backgrounds")
    )
    chosen = config["score"]["overlay_cameras"]
    chosen = None if chosen == "all" else [str(c) for c in chosen]
    paths = capture_files(
        frames, ("meshes", "ground_truth", *observed), calibration=True
    )
    paths += capture_files(
        chunk_overlay_frames(wildcards.chunk), ("images",), cameras=chosen
    )
    return list(dict.fromkeys(paths))


def previous_track(wildcards):
    """The cages of the chunk just before this one (none for the first chunk)."""
    names = chunks()
    at = names.index(wildcards.chunk)
    return [f"{OUT}/track/cages_{names[at - 1]}.h5"] if at else []


def track_sources(wildcards):
    """What track reads for a chunk: the frames' reconstructions, their silhouettes (or
    the images and backgrounds they are cut from) and the calibration."""
    capture, _ = opened_capture(capture_info()["root"])
    kinds = ("reconstructions",) + (
        ("silhouettes",) if capture.has("silhouettes") else ("images", "backgrounds")
    )
    return capture_files(chunk_table()[wildcards.chunk], kinds, calibration=True)


def player_sources(wildcards):
    """What player reads of the capture: every frame's mesh (the error colours; a track
    capture's ground truth through check_truth's file) and the cameras."""
    return capture_files(capture_info()["frames"], ("meshes",), calibration=True)


def want_pictures():
    """Whether the player shows the camera images: the setting player.images, and a
    capture that has them."""
    if not config["player"]["images"]:
        return False
    capture, _ = opened_capture(capture_info()["root"])
    return capture.has("images")


def player_pictures(wildcards):
    """The player's camera pictures (player_pictures), when it shows them."""
    return [rules.player_pictures.output[0]] if want_pictures() else []


def picture_sources(wildcards):
    """What player_pictures reads: every frame's images and the cameras."""
    return capture_files(capture_info()["frames"], ("images",), calibration=True)


def all_capture_files(wildcards):
    """What the check reads: every file of the capture (only the files that exist: the
    check names the missing ones, and a capture it cannot list is the folder itself)."""
    if SYNTHETIC:
        return [CAPTURE_DIR]
    try:
        capture, cams = opened_capture(CAPTURE_DIR)
    except InputError:
        return [CAPTURE_DIR]
    paths = [capture.root / MANIFEST, capture.template_path, *capture.camera_paths()]
    paths += [capture.cage_path] if capture.cage_path is not None else []
    paths += frame_files(capture, [c.name for c in cams], capture.frames)
    return [str(p) for p in dict.fromkeys(paths) if p.is_file()]


# What a job asks a scheduler for: memory (mem_mb) and time (runtime, minutes), from
# measurements scaled by the job's sizes (cagetrack/resources.yaml; threads are in the
# rules). The figures and how they were measured are in docs/cluster.md.
MIN_RUNTIME = costs.model()["min_runtime"]


def job_size(wildcards, frames_read=None):
    """The sizes of a job's work: the reference's before the capture is checked (a dry
    run). ``frames_read``: the frames a whole-sequence job reads when not all of them
    (a function returning their list)."""
    try:
        info = capture_info()
    except IncompleteCheckpointException:
        return costs.reference_sizes()
    _, cameras = opened_capture(info["root"])
    frames = len(info["frames"])
    chunk = getattr(wildcards, "chunk", None)
    mesh = getattr(wildcards, "mesh", None)
    return {
        # A rebind job's work grows with its mesh, not the template.
        "vertices": rebind_vertices(mesh) if mesh else info["model_vertices"],
        "frames": frames,
        "job_frames": (
            len(chunk_table()[chunk])
            if chunk
            else len(frames_read()) if frames_read else frames
        ),
        "megapixels": sum(c.width * c.height for c in cameras) / 1e6,
        "cage": config["cage"]["vertices"],
    }


def mem_mb(name, frames_read=None):
    """The memory request of rule ``name``, MB, as a function of a job and its attempt
    (``frames_read`` as for job_size)."""
    return lambda wildcards, attempt: costs.mem_mb(
        name,
        job_size(wildcards, frames_read),
        attempt,
        chunk=hasattr(wildcards, "chunk"),
    )


def runtime(name, frames_read=None):
    """The time limit of rule ``name``, minutes, as a function of a job (``frames_read``
    as for job_size)."""
    return lambda wildcards: costs.runtime(
        name, job_size(wildcards, frames_read), chunk=hasattr(wildcards, "chunk")
    )
