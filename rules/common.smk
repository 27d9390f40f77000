# Shared by every file of the workflow. The validated config, where the capture is and
# where outputs go, and the helpers that turn the capture's frames into chunks.

import json
import sys
from pathlib import Path

from snakemake.utils import validate

from cagetrack.capture.frames import chunked, evenly_spaced, format_frames
from cagetrack.capture.folder import capture_name
from cagetrack.errors import InputError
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
    NAME = "synthetic"
    CAPTURE_DIR = f"results/{NAME}/capture"
else:
    CAPTURE_DIR = str(Path(config["capture"]).resolve())
    try:
        NAME = capture_name(CAPTURE_DIR)
    except InputError as exc:
        sys.exit(f"error: {exc}")

OUT = f"results/{NAME}"
LOGS = f"logs/{NAME}"
BENCH = f"benchmarks/{NAME}"

# Only harmonic coordinates need the tets.
HARMONIC = config["coordinates"] == "harmonic"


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


def overlay_frames(wildcards):
    """The chunk's share of the evenly spaced overlay frames, as a frame list."""
    count = config["overlay_frames"]
    picked = set(evenly_spaced(capture_info()["frames"], count)) if count else set()
    return ",".join(str(f) for f in chunk_table()[wildcards.chunk] if f in picked)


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
