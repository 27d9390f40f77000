"""A short real-data check on a few frames of the MIT crane sequence (../shared/data/crane),
skipped where the data is absent: the cage built from the motion is valid and spans it."""

from pathlib import Path

import numpy as np
import pytest

from cagetrack.cage.build import build_cage, local_clearance
from cagetrack.cage.check import check_cage
from cagetrack.cage.motion import limb_contacts
from cagetrack.coords.mean_value import mean_value_coordinates
from cagetrack.coords.subspace import subspace_projection
from cagetrack.geom.distance import signed_distance
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.io.meshio import read_mesh

CRANE = Path(__file__).resolve().parents[2] / "shared" / "data" / "crane" / "meshes"
FRAMES = (0, 20, 45, 70, 95, 120, 150, 174)

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not CRANE.is_dir(), reason="crane data not available")]


@pytest.fixture(scope="module")
def crane():
    faces = read_mesh(CRANE / "mesh_0000.obj")[1]
    return np.stack([read_mesh(CRANE / f"mesh_{f:04d}.obj")[0] for f in FRAMES]), faces


def test_limb_contacts_prefer_the_open_pose(crane):
    seq, _ = crane
    counts = limb_contacts(seq)
    assert counts[FRAMES.index(0)] == 0            # arms out, legs apart
    assert counts[FRAMES.index(95)] > 20           # a leg raised against the other


def test_motion_cage_is_valid_and_spans_the_frames(crane):
    seq, faces = crane
    cage_v, cage_f = build_cage(seq[0], faces, target_vertices=141, frames=seq)
    diag = bbox_diagonal(seq[0])
    report = check_cage(cage_v, cage_f, model_vertices=seq[0])
    assert abs(report["vertices"] - 141) <= 14 and report["genus"] == 0
    # Every vertex clears the cage by its clearance: 0.5 % of the diagonal, less where the
    # legs part below the crotch (never under a quarter of it).
    local = local_clearance(seq[0], seq, 0.005 * diag)
    assert (local < 0.005 * diag).any()
    assert (signed_distance(seq[0], cage_v, cage_f)[0] >= local * (1 - 1e-9)).all()
    assert report["min_clearance"] >= 0.25 * 0.005 * diag * (1 - 1e-9)
    # Subspace optimum over these frames (least squares onto span(H), every 5th vertex),
    # mean value coordinates: 0.28 % of the diagonal on the whole sequence (benchmark).
    points = np.arange(0, seq.shape[1], 5)
    motion = seq[:, points]
    fitted = subspace_projection(mean_value_coordinates(seq[0, points], cage_v, cage_f), motion)
    rms = np.sqrt(np.mean(np.sum((motion - fitted) ** 2, axis=2)))
    assert rms < 0.0035 * diag
