"""Shared fixtures: a small cage and template, and a rig built on them once per session."""

import itertools
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from cagetrack.coords.tetmesh import TetMesh, boundary_faces
from cagetrack.geom.distance import surface_distance
from cagetrack.geom.mesh import bbox_diagonal, tet_signed_volumes
from cagetrack.export.animation import write_animation
from cagetrack.io.meshio import read_mesh
from cagetrack.rig.build import build_harmonic_rig, build_mean_value_rig
from cagetrack.synth.figures import capsule
from cdp import pytest_runtest_setup  # noqa: F401  (the browser tests' gate)

REPO = Path(__file__).resolve().parent.parent

# The small rig's cage and template (see small_cage, small_rig).
SMALL_BOX = ([-0.55, -0.25, -0.25], [0.55, 0.25, 0.25])
# Grid cells along x, y, z: even, so the subdivided cage's vertices (corners, edge and
# face midpoints) are grid nodes; cells 0.046 x 0.042 x 0.042, near cubes, about the
# size of fTetWild's at edge_length 0.08 with one refinement.
SMALL_CELLS = (24, 12, 12)


def box_cage(lo, hi):
    """A closed, outward-oriented box (8 vertices, 12 triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                  for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def write_box_animation(capture, path):
    """A capture's frames as a cage animation at ``path``: a box cage 0.1 larger than
    every frame, its mean value rig of the template, the cages fitted to each frame by
    least squares. Returns the frames' vertices, (F, m, 3)."""
    template, faces = read_mesh(capture.template_path)
    truth = np.stack([capture.read_frame(f, expect_vertices=template.shape[0])
                      for f in capture.frames])
    cage, cage_faces = box_cage(truth.min(axis=(0, 1)) - 0.1, truth.max(axis=(0, 1)) + 0.1)
    rig = build_mean_value_rig(cage, cage_faces, template, faces)
    cages = np.stack([np.linalg.lstsq(rig.weights, t, rcond=None)[0] for t in truth])
    write_animation(path, rig, np.array(capture.frames), cages, fps=capture.fps,
                    name=capture.name, units="m", up="y")
    return truth


def box_tetmesh(lo, hi, cells, cage_vertices, cage_faces):
    """A structured tet grid of the box [lo, hi] as a TetMesh on a cage of that box.

    ``cells`` (3 ints) cubes along each axis, each split into the six tets around its
    diagonal from the low to the high corner (Kuhn's triangulation, conforming). The grid's
    boundary lies exactly on the box's faces, so the cage (any triangulation of the box)
    holds every boundary node: no snapping, and the same mesh on every run.
    """
    lo, hi, cells = np.asarray(lo, float), np.asarray(hi, float), np.asarray(cells)
    axes = [np.linspace(lo[d], hi[d], cells[d] + 1) for d in range(3)]
    vertices = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    index = np.arange(vertices.shape[0]).reshape(cells + 1)
    corner = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"),
                      axis=-1).reshape(-1, 3)
    tets = []
    for order in itertools.permutations(range(3)):
        path, step = [corner.copy()], corner.copy()
        for axis in order:                   # the low corner to the high one, axis by axis
            step = step.copy()
            step[:, axis] += 1
            path.append(step)
        tets.append(np.stack([index[tuple(p.T)] for p in path], axis=1))
    tets = np.concatenate(tets)
    flip = tet_signed_volumes(vertices, tets) < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    boundary = np.unique(boundary_faces(tets))
    gap, face, bary = surface_distance(vertices[boundary], cage_vertices, cage_faces)
    assert gap.max() < 1e-12, "the cage is not the box"
    return TetMesh(vertices=vertices, tets=tets, boundary=boundary, boundary_face=face,
                   boundary_bary=bary, max_snap=0.0)


def small_cage():
    """The small rig's cage: the box subdivided once at its edge midpoints (26 vertices)."""
    import pymeshlab

    cv, cf = box_cage(*SMALL_BOX)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(cv, cf))
    ms.meshing_surface_subdivision_midpoint(iterations=1)
    return ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()


@pytest.fixture(scope="session")
def small_tetmesh():
    """The small rig's tet mesh: a structured grid of its cage's box (the same every run)."""
    cv, cf = small_cage()
    return box_tetmesh(*SMALL_BOX, SMALL_CELLS, cv, cf)


@pytest.fixture(scope="session")
def small_rig(small_tetmesh):
    """Harmonic rig of a coarse capsule (~200 vertices) in a subdivided box cage."""
    tv, tf = capsule(length=0.6, radius=0.15, around=12, along=8, cap_rings=4)
    cv, cf = small_cage()
    return build_harmonic_rig(small_tetmesh, cv, cf, tv, tf)


def rigid_cages(rig, frames):
    """The rest cage turning 3 degrees and moving 1 % of the diagonal a frame.

    About an axis across the capsule's: its turns about its own axis are invisible.
    """
    diag = bbox_diagonal(rig.template_vertices)
    centre = rig.cage_vertices.mean(axis=0)
    cages = []
    for f in range(frames):
        r = Rotation.from_rotvec(np.radians(3.0 * f) * np.array([0.0, 0.96, 0.28]))
        cages.append((rig.cage_vertices - centre) @ r.as_matrix().T + centre
                     + f * 0.01 * diag * np.array([1.0, 0.5, 0.0]))
    return np.stack(cages)


def surface_rms(rig, cage, truth):
    """RMS distance of a cage's mesh vertices to the true surface, fraction of the diagonal."""
    dist = surface_distance(rig.weights @ cage, truth, rig.template_faces)[0]
    return np.sqrt(np.mean(dist ** 2)) / bbox_diagonal(rig.template_vertices)


def workflow_command(workdir, *args):
    """``snakemake --cores 2`` of this repository's workflow in ``workdir``, as a list."""
    return [sys.executable, "-m", "snakemake", "--cores", "2", "-s", str(REPO / "Snakefile"),
            "--directory", str(workdir), *args]


def run_workflow(workdir, *args):
    """:func:`workflow_command`, run to its end (output captured)."""
    return subprocess.run(workflow_command(workdir, *args), capture_output=True, text=True)


def _shared_root(config, tmp_path_factory):
    """The folder the session's workers share: the session's base temporary folder, or
    of a pytest-xdist worker the one holding each worker's."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if hasattr(config, "workerinput") else base


@pytest.fixture(scope="session", autouse=True)
def _shared_run_started(request, tmp_path_factory):
    """Starts :func:`synthetic_run`'s workflow when the session begins, if any selected
    test uses it: it runs beside the tests before them (most of them use one core of
    two). Of several pytest-xdist workers, the first to get here starts it, for all.
    Yields the shared folder (its ``work`` the working directory; ``rc`` appears
    when the run ends, holding its exit status; ``snakemake.out`` its output) or None.
    At the session's end the run is ended if it is still running, but a worker waits
    for it: another may still need it."""
    if not any("synthetic_run" in item.fixturenames for item in request.session.items):
        yield None
        return
    root = _shared_root(request.config, tmp_path_factory) / "shared"
    try:
        root.mkdir()
    except FileExistsError:          # another worker started it
        yield root
        return
    command = " ".join(map(shlex.quote, workflow_command(root / "work")))
    proc = subprocess.Popen(["sh", "-c", f"{command} > snakemake.out 2>&1; "
                             "echo $? > rc.part && mv rc.part rc"], cwd=root,
                            start_new_session=True)
    try:
        yield root
    finally:
        if proc.poll() is None and not hasattr(request.config, "workerinput"):
            os.killpg(proc.pid, signal.SIGTERM)
        proc.wait()


@pytest.fixture(scope="session")
def synthetic_run(_shared_run_started):
    """The workflow run once on its embedded synthetic capture, default settings, for
    every test that only reads its results: its working directory."""
    root = _shared_run_started
    deadline = time.monotonic() + 1800
    while not (root / "rc").exists():
        assert time.monotonic() < deadline, "the shared run has not ended in 30 minutes"
        time.sleep(0.2)
    assert (root / "rc").read_text().strip() == "0", \
        (root / "snakemake.out").read_text()[-3000:]
    return root / "work"
