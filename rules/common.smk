# Shared by every file of the workflow. The validated config, where the capture is and
# where outputs go, and the helpers that turn the capture's frames into chunks.

import functools
import json
import math
import re
import sys
from pathlib import Path

from snakemake.exceptions import IncompleteCheckpointException
from snakemake.utils import validate

from cagetrack.cage.motion import motion_frames
from cagetrack.capture.frames import chunked, evenly_spaced, format_frames
from cagetrack.capture.folder import MANIFEST, frame_files, load_capture
from cagetrack.errors import InputError
from cagetrack.io.meshio import read_mesh
from cagetrack.settings import check_config

try:
    check_config(config)
except InputError as exc:
    sys.exit(f"error: {exc}")
# Fills in the defaults of keys the config leaves out.
validate(config, Path(workflow.basedir) / "schemas" / "config.schema.yaml")
if config["constraints_file"] and not Path(config["constraints_file"]).is_file():
    sys.exit(
        f"error: setting constraints_file: {config['constraints_file']}: not found"
    )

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
HARMONIC = config["coordinates"] == "harmonic"


def rebind_table():
    """{name: path} of the rebind_meshes setting: each a file inside the capture folder,
    named by its file name without the extension (unique)."""
    table = {}
    for entry in config["rebind_meshes"]:
        where = f"error: setting rebind_meshes: {entry}"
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
    count = config["overlay_frames"]
    picked = set(evenly_spaced(capture_info()["frames"], count)) if count else set()
    return [f for f in chunk_table()[chunk] if f in picked]


def overlay_frames(wildcards):
    """The chunk's share of the overlay frames as a stage argument."""
    return ",".join(str(f) for f in chunk_overlay_frames(wildcards.chunk))


def overlay_cameras():
    """The overlay_cameras setting as the score stage's argument: "all" or "1,5"."""
    chosen = config["overlay_cameras"]
    return chosen if chosen == "all" else ",".join(str(c) for c in chosen)


def stage(name):
    """Command line of a stage script: run by the interpreter that runs Snakemake, from
    this repository, so the workflow works from any --directory without an active venv.
    """
    return f"{sys.executable} {Path(workflow.basedir) / 'stages' / name}.py"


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
    if (
        config["laplacian_weight"] != "auto"
        and config["constraint_strategy"] != "adaptive"
    ):
        return capture_files()
    frames = evenly_spaced(
        capture_info()["frames"], config["weight_calibration_frames"]
    )
    return capture_files(frames, ("meshes",))


def score_sources(wildcards):
    """What score reads for a chunk: the true meshes, the observed silhouettes (or the
    images and backgrounds they are cut from), and the images its overlays are drawn on.
    """
    capture, _ = opened_capture(capture_info()["root"])
    frames = chunk_table()[wildcards.chunk]
    observed = (
        ("silhouettes",) if capture.has("silhouettes") else ("images", "backgrounds")
    )
    chosen = config["overlay_cameras"]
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
    """What track reads for a chunk: the frames' reconstructions and, unless the
    silhouette terms are off, their silhouettes (or the images and backgrounds they are
    cut from) and the calibration."""
    capture, _ = opened_capture(capture_info()["root"])
    silhouettes = config["track_silhouette_weight"] > 0
    kinds = ("reconstructions",)
    if silhouettes:
        kinds += (
            ("silhouettes",)
            if capture.has("silhouettes")
            else ("images", "backgrounds")
        )
    return capture_files(chunk_table()[wildcards.chunk], kinds, calibration=silhouettes)


def player_sources(wildcards):
    """What player reads: every frame's mesh (the error colours; a track capture's ground
    truth through check_truth's file), the cameras and, when it embeds them, the images.
    """
    kinds = ("meshes",) + (("images",) if config["player_images"] else ())
    return capture_files(capture_info()["frames"], kinds, calibration=True)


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
# measurements, scaled by the capture's size (threads are in the rules). The figures and
# how they were measured are in docs/cluster.md.

# The capture the costs were measured on: crane (a full run's benchmarks/crane/*.tsv).
CRANE = {
    "vertices": 10002,
    "frames": 175,
    "job_frames": 25,
    "megapixels": 8 * 1.92,
    "cage": 141,
}
# Per rule: (MB of the stage started on nothing, KB per template vertex, MB per megapixel
# of all cameras, whether these two grow with the job's frames). The first is the
# stage's peak RSS with --help (its imports); the others are crane's peak RSS over that,
# or the scale rows of tests/benchmarks/bench_fit.py where crane's data are too small
# to show (plan_fit); per crane job: 25 frames for a chunk, 175 for the whole sequence.
MEMORY = {
    "prepare_cage": (148, 16.1, 0, False),
    # The tets grow with the cage and tet_edge_length, not the capture.
    "tetrahedralize": (160, 0, 0, False),
    # For 141 cage vertices; grows with them.
    "rig": (137, 8.5, 0, False),
    "plan_fit": (138, 1.1, 0, False),
    "fit": (85, 1.1, 0, True),
    "regenerate": (133, 2.1, 0, True),
    # crane's score peaked at 305 MB for 25 frames and 972 MB for 175: the 3-D errors
    # are vectorized over the chunk's frames and faces.
    "score": (161, 11.1, 2.1, True),
    "export": (213, 9.8, 0, False),
    # 612 MB for crane's template subdivided once (40002 vertices).
    "rebind": (213, 10.0, 0, False),
    "report": (213, 0, 6.6, False),
    # 1067 MB on crane: every frame's mesh and (downscaled) pictures.
    "player": (218, 10, 49, True),
    # An estimate from tests/benchmarks/bench_track.py on crane (the rig's H, 20k-point
    # clouds): not measured through a SLURM job yet.
    "track": (150, 20, 0, False),
}
# Per rule: (seconds of one crane job, what its time grows with: the product of the ratios
# of these sizes to crane's; "a|b": the larger of two).
TIME = {
    "prepare_cage": (7.8, ["vertices"]),
    "tetrahedralize": (4.5, []),
    "rig": (1.1, ["vertices", "cage"]),
    "plan_fit": (0.9, ["vertices"]),
    "fit": (1.3, ["vertices", "job_frames"]),
    "regenerate": (1.2, ["vertices", "job_frames"]),
    "score": (5.4, ["job_frames", "megapixels|vertices"]),
    # 1.35 times the export without the rig files (paired runs at load 10).
    "export": (1.6, ["frames|vertices"]),
    # Per 10002 vertices: 25 s for crane's template subdivided once at load 13.
    "rebind": (6.2, ["frames|vertices"]),
    "report": (2.1, ["frames|megapixels"]),
    # Measured at load 6 (the others on the quiet machine).
    "player": (86, ["frames", "megapixels|vertices"]),
    # 62-92 ms of CPU a frame on crane (bench_track.py), 25 frames.
    "track": (2.3, ["job_frames"]),
}
# Snakemake itself runs in every cluster job (the executor's job step): its peak RSS.
SNAKEMAKE_MB = 150
# Memory 1.5x the estimate (and 1.5x more at each retry), time 3x: a job over its
# memory or time is killed, one under it only holds a slot longer.
MEMORY_MARGIN, TIME_MARGIN, MIN_RUNTIME = 1.5, 3, 5


def job_size(wildcards):
    """The sizes of a job's work: crane's before the capture is checked (a dry run)."""
    try:
        info = capture_info()
    except IncompleteCheckpointException:
        return dict(CRANE)
    _, cameras = opened_capture(info["root"])
    frames = len(info["frames"])
    chunk = getattr(wildcards, "chunk", None)
    mesh = getattr(wildcards, "mesh", None)
    return {
        # A rebind job's work grows with its mesh, not the template.
        "vertices": rebind_vertices(mesh) if mesh else info["model_vertices"],
        "frames": frames,
        "job_frames": len(chunk_table()[chunk]) if chunk else frames,
        "megapixels": sum(c.width * c.height for c in cameras) / 1e6,
        "cage": config["cage_vertices"],
    }


def mem_mb(name):
    """The memory request of rule ``name``, MB, as a function of a job and its attempt."""
    base, kb_per_vertex, mb_per_megapixel, per_frame = MEMORY[name]

    def request(wildcards, attempt):
        size = job_size(wildcards)
        growth = kb_per_vertex * size["vertices"] / 1e3
        growth += mb_per_megapixel * size["megapixels"]
        if name == "rig":
            growth *= size["cage"] / CRANE["cage"]
        if per_frame:
            chunk = getattr(wildcards, "chunk", None)
            growth *= size["job_frames"] / CRANE["job_frames" if chunk else "frames"]
        estimate = base + growth
        margin = MEMORY_MARGIN**attempt
        return SNAKEMAKE_MB + 100 * math.ceil(margin * estimate / 100)

    return request


def runtime(name):
    """The time limit of rule ``name``, minutes, as a function of a job."""
    seconds, grows_with = TIME[name]

    def request(wildcards):
        size = job_size(wildcards)
        ratio = math.prod(
            max(size[k] / CRANE[k] for k in term.split("|")) for term in grows_with
        )
        return max(MIN_RUNTIME, math.ceil(TIME_MARGIN * seconds * ratio / 60))

    return request
