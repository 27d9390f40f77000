"""Tracking real performances from each kind of reconstruction: never worse than from
the silhouettes alone. A few frames of crane and pdance (../shared/data), when present."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cagetrack.cage import build_cage
from cagetrack.geom import bbox_diagonal
from cagetrack.io import read_mesh
from cagetrack.rig import build_mean_value_rig
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth import DEFAULTS, KINDS, reconstruct, ring_rig
from cagetrack.track import Tracker

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
SEQUENCES = [name for name in ("crane", "pdance") if (DATA / name / "meshes").is_dir()]
# Every third frame of the first 18: six frames of real motion at a third of the rate.
FRAMES = list(range(0, 18, 3))

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not SEQUENCES, reason="crane and pdance not available")]


@pytest.fixture(scope="module", params=SEQUENCES)
def performance(request):
    """A sequence's frames, its rig (a generated cage, mean value coordinates), 6
    cameras of 320 x 240 and every frame's silhouettes."""
    meshes = DATA / request.param / "meshes"
    faces = read_mesh(meshes / "mesh_0000.obj")[1]
    frames = np.stack([read_mesh(meshes / f"mesh_{f:04d}.obj")[0] for f in FRAMES])
    cage = build_cage(frames[0], faces)
    rig = build_mean_value_rig(*cage, frames[0], faces)
    cameras = ring_rig(frames, cameras=6, width=320, height=240)
    masks = [[render_silhouette(v, faces, c, closed=True) for c in cameras] for v in frames]
    return frames, rig, cameras, masks


def rms(performance, kind):
    """RMS vertex error over the frames, fraction of the diagonal, tracked from the
    silhouettes and a reconstruction of ``kind`` (None: the silhouettes alone)."""
    frames, rig, cameras, masks = performance
    tracker = Tracker(rig)
    tracker.start([])
    errors = []
    for k, (truth, m) in enumerate(zip(frames, masks)):
        points = normals = None
        if kind:
            options = replace(DEFAULTS[kind], points=5000)
            points, normals = reconstruct(kind, truth, rig.template_faces, cameras, m, options,
                                          np.random.default_rng([3, k]))
        decided = "visual_hull" if kind == "visual-hull" else "surface"
        result = tracker.track(tracker.observe(points=points, normals=normals, kind=decided,
                                               masks=m, cameras=cameras))
        errors.append(np.mean(np.sum((rig.weights @ result.cage - truth) ** 2, axis=1)))
    return np.sqrt(np.mean(errors)) / bbox_diagonal(rig.template_vertices)


def test_a_reconstruction_never_tracks_a_performance_worse_than_its_silhouettes(performance):
    alone = rms(performance, None)
    tracked = {kind: rms(performance, kind) for kind in KINDS}
    # A surface fixes what the outline does not; a hull says what the silhouettes say.
    assert tracked["points"] < alone and tracked["stereo"] < alone, (alone, tracked)
    assert tracked["visual-hull"] <= alone, (alone, tracked)
