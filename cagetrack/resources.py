"""What a workflow job asks a scheduler for: memory (MB) and time (minutes).

A rule's cost is measured once on a reference capture and scaled by the job's sizes;
the constants are in ``resources.yaml`` beside this module (see docs/cluster.md).
A job's sizes are a dict of ``vertices`` (template), ``frames`` (capture),
``job_frames`` (the job's), ``megapixels`` (of all cameras) and ``cage`` (cage
vertices), the keys of the model's ``reference``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

from cagetrack.io.yamlio import load_yaml

MODEL_FILE = Path(__file__).with_name("resources.yaml")


@functools.cache
def model() -> dict:
    """The cost model of ``resources.yaml``: reference sizes, margins, per-rule costs."""
    with open(MODEL_FILE, encoding="utf-8") as fh:
        return load_yaml(fh)


def reference_sizes() -> dict:
    """The sizes of the capture the costs were measured on (a copy)."""
    return dict(model()["reference"])


def _ratio(term: str, size: dict, chunk: bool) -> float:
    """How many times the reference's ``term`` the job's is ("a|b": the larger)."""
    ref = model()["reference"]

    def one(key: str) -> float:
        if key == "job_frames":
            return size[key] / ref["job_frames" if chunk else "frames"]
        return size[key] / ref[key]

    return max(one(key) for key in term.split("|"))


def mem_mb(rule: str, size: dict, attempt: int = 1, *, chunk: bool) -> int:
    """The memory request of a job of ``rule``, MB.

    Parameters
    ----------
    rule : str
        A rule of the model.
    size : dict
        The job's sizes (see the module docstring).
    attempt : int
        1 for the first try; each retry asks ``memory_margin`` times more.
    chunk : bool, keyword-only
        Whether the job runs on a chunk of frames (else on the whole sequence).

    Returns
    -------
    int
        Snakemake's own memory plus ``memory_margin ** attempt`` times the estimate,
        rounded up to 100 MB.
    """
    m = model()
    cost = m["rules"][rule]["memory"]
    growth = cost["kb_per_vertex"] * size["vertices"] / 1e3
    growth += cost["mb_per_megapixel"] * size["megapixels"]
    growth *= math.prod(_ratio(term, size, chunk) for term in cost["scales_with"])
    estimate = cost["base_mb"] + growth
    return m["snakemake_mb"] + 100 * math.ceil(m["memory_margin"] ** attempt * estimate / 100)


def runtime(rule: str, size: dict, *, chunk: bool) -> int:
    """The time limit of a job of ``rule``, whole minutes: ``time_margin`` times the
    estimate, at least ``min_runtime``. Parameters as :func:`mem_mb`."""
    m = model()
    cost = m["rules"][rule]["time"]
    ratio = math.prod(_ratio(term, size, chunk) for term in cost["scales_with"])
    return max(m["min_runtime"], math.ceil(m["time_margin"] * cost["seconds"] * ratio / 60))
