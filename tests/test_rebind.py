"""Another mesh in the same cage: its coordinates in the rig (harmonic: interpolated in
the rig's tets; mean value: in closed form), and the workflow's rebind stage."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pymeshlab
import pytest
from conftest import box_cage
from rig_scenes import bending_cages

from cagetrack.coords.mean_value import mean_value_coordinates
from cagetrack.coords.tetmesh import tetrahedralize_cage
from cagetrack.export.animation import read_animation
from cagetrack.export.gltf import read_glb_rig
from cagetrack.export.usd_rig import read_usd_rig
from cagetrack.geom.mesh import bbox_diagonal, unique_edges
from cagetrack.io.meshio import read_mesh, write_mesh
from cagetrack.rig.build import build_harmonic_rig, build_mean_value_rig
from cagetrack.rig.rebind import OutsideCage, rebind_weights, rebound_rig
from cagetrack.rig.store import read_rig, write_rig
from cagetrack.synth.figures import capsule

REPO = Path(__file__).resolve().parent.parent


def subdivided(vertices, faces):
    """Every triangle split in four at its edge midpoints: (vertices, faces, edges), the
    old vertices first, then one per edge of ``edges`` (e, 2)."""
    edges = unique_edges(faces)
    index = {tuple(e): len(vertices) + i for i, e in enumerate(edges)}
    mid = np.array([[index[tuple(sorted((f[a], f[b])))] for a, b in ((0, 1), (1, 2), (2, 0))]
                    for f in faces])
    a, b, c = faces.T
    ab, bc, ca = mid.T
    new_faces = np.concatenate([np.stack(t, axis=1) for t in
                                ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return np.vstack([vertices, vertices[edges].mean(axis=1)]), new_faces, edges


@pytest.fixture(scope="module")
def rigs():
    """A capsule in a subdivided box cage, rigged both ways, with its tet mesh."""
    tv, tf = capsule(length=0.6, radius=0.15, around=12, along=8, cap_rings=4)
    cv, cf = box_cage([-0.55, -0.25, -0.25], [0.55, 0.25, 0.25])
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(cv, cf))
    ms.meshing_surface_subdivision_midpoint(iterations=1)
    cv, cf = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
    tets = tetrahedralize_cage(cv, cf, edge_length=0.08)
    return {"harmonic": build_harmonic_rig(tets, cv, cf, tv, tf),
            "mean_value": build_mean_value_rig(cv, cf, tv, tf), "tets": tets}


def inside_points(rig, count, seed):
    """Random points well inside the cage (a box 0.8 times the cage's around its centre)."""
    rng = np.random.default_rng(seed)
    lo, hi = rig.cage_vertices.min(axis=0), rig.cage_vertices.max(axis=0)
    centre, half = (lo + hi) / 2, 0.4 * (hi - lo)
    return centre + half * rng.uniform(-1, 1, size=(count, 3))


def test_the_template_rebound_is_h_for_harmonic_coordinates(rigs):
    rig = rigs["harmonic"]
    # H is the tet-vertex coordinates interpolated at the template: rebinding it
    # interpolates them again, the same tets, the same barycentric coordinates.
    got = rebind_weights(rig.template_vertices, rig, rigs["tets"])
    np.testing.assert_allclose(got, rig.weights, rtol=0, atol=1e-13)


def test_the_template_rebound_is_h_for_mean_value_coordinates(rigs):
    rig = rigs["mean_value"]
    got = rebind_weights(rig.template_vertices, rig)
    np.testing.assert_allclose(got, rig.weights, rtol=0, atol=1e-13)


def test_the_tet_weights_survive_the_rig_file(rigs, tmp_path):
    write_rig(tmp_path / "rig.h5", rigs["harmonic"])
    back = read_rig(tmp_path / "rig.h5", tet_weights=True)
    assert (back.tet_weights == rigs["harmonic"].tet_weights).all()
    assert read_rig(tmp_path / "rig.h5").tet_weights is None          # only when asked
    write_rig(tmp_path / "mv.h5", rigs["mean_value"])
    assert read_rig(tmp_path / "mv.h5", tet_weights=True).tet_weights is None


@pytest.mark.parametrize("coordinates", ["harmonic", "mean_value"])
def test_a_rebound_mesh_is_itself_at_rest_and_follows_affine_motion(rigs, coordinates):
    rig = rigs[coordinates]
    points = inside_points(rig, 300, seed=1)
    w = rebind_weights(points, rig, rigs["tets"])
    assert np.abs(w.sum(axis=1) - 1).max() < 1e-12
    # Linear precision: at the rest cage, the points themselves (float rounding of a
    # sum of n products of unit size).
    np.testing.assert_allclose(w @ rig.cage_vertices, points, rtol=0, atol=1e-12)
    rng = np.random.default_rng(2)
    for _ in range(3):
        a = np.eye(3) + 0.3 * rng.normal(size=(3, 3))
        t = rng.normal(size=3)
        np.testing.assert_allclose(w @ (rig.cage_vertices @ a.T + t), points @ a.T + t,
                                   rtol=0, atol=1e-11)


def test_mean_value_rebinding_is_the_closed_form(rigs):
    rig = rigs["mean_value"]
    points = inside_points(rig, 100, seed=3)
    np.testing.assert_allclose(rebind_weights(points, rig),
                               mean_value_coordinates(points, rig.cage_vertices,
                                                      rig.cage_faces), rtol=0, atol=0)


@pytest.mark.parametrize("coordinates", ["harmonic", "mean_value"])
def test_a_subdivided_template_follows_the_regenerated_edge_midpoints(rigs, coordinates):
    rig = rigs[coordinates]
    vertices, faces, edges = subdivided(rig.template_vertices, rig.template_faces)
    rebound = rebound_rig(rig, vertices, faces, rigs["tets"])
    m = rig.template_vertices.shape[0]
    np.testing.assert_allclose(rebound.weights[:m], rig.weights, rtol=0, atol=1e-12)
    cages = bending_cages(rig)
    meshes = rig.weights @ cages                                   # (F, m, 3)
    moved = rebound.weights @ cages
    chord = meshes[:, edges].mean(axis=2)                          # (F, e, 3)
    off = np.linalg.norm(moved[:, m:] - chord, axis=2)
    length = np.linalg.norm(np.diff(rig.template_vertices[edges], axis=1)[:, 0], axis=1)
    assert (off <= chord_bound(40.0) * length).all()
    assert off[0].max() < 1e-12                         # the first frame is the rest cage
    assert off.max() > 1e-4 * length.max()              # the bend is felt


def test_a_mesh_partly_outside_the_cage_is_refused(rigs):
    rig = rigs["harmonic"]
    points = inside_points(rig, 50, seed=4)
    points[:7] += np.array([2.0, 0.0, 0.0])                        # seven beyond +x
    with pytest.raises(OutsideCage, match="7 of 50 vertices are outside the cage") as info:
        rebind_weights(points, rig, rigs["tets"])
    assert (info.value.outside, info.value.total) == (7, 50)


def test_a_harmonic_rig_without_its_tets_is_refused(rigs):
    rig = rigs["harmonic"]
    points = inside_points(rig, 5, seed=5)
    with pytest.raises(ValueError, match="tet mesh of"):
        rebind_weights(points, rig)
    bare = type(rig)(**{**rig.__dict__, "tet_weights": None})
    with pytest.raises(ValueError, match="tets/weights"):
        rebind_weights(points, bare, rigs["tets"])


def chord_bound(bend_deg):
    """How far, per unit of its length, an edge's image may leave the chord of its ends'
    images when the motion turns it by at most ``bend_deg`` along its length.

    The image's midpoint minus the chord's is half the difference of the integrals of
    the motion's derivative over the edge's two halves; for rotations at most ``bend``
    apart that is at most (l / 2) 2 sin(bend / 2) / 2 = (l / 2) sin(bend / 2).
    """
    return 0.5 * np.sin(np.radians(bend_deg) / 2)


def snakemake(workdir, *args):
    return subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "-s",
                           str(REPO / "Snakefile"), "--directory", str(workdir), *args],
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def capture_with_meshes(tmp_path_factory):
    """The tiny procedural capture with two more meshes: the template subdivided at its
    edge midpoints, and the same with a corner pulled out of the cage."""
    root = tmp_path_factory.mktemp("capture")
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "synth_capture.py"),
                           "--out", str(root / "capture")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    capture = root / "capture"
    v, f = read_mesh(capture / "meshes" / "mesh_0000.obj")
    fine_v, fine_f, edges = subdivided(v, f)
    write_mesh(capture / "extra" / "finer.obj", fine_v, fine_f)
    far = fine_v.copy()
    far[:4] += bbox_diagonal(v)
    write_mesh(capture / "extra" / "outside.ply", far, fine_f)
    return capture, v.shape[0], edges


@pytest.mark.slow
def test_the_workflow_drives_a_rebound_mesh(capture_with_meshes, tmp_path):
    capture, m, edges = capture_with_meshes
    proc = snakemake(tmp_path, "--config", f"capture={capture}",
                     "rebind={meshes: [extra/finer.obj]}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp_path / "results" / "synthetic"
    template = read_animation(out / "export" / "cage_animation.h5")
    finer = read_animation(out / "rebind" / "finer" / "cage_animation.h5")
    assert (finer["frames"] == template["frames"]).all()
    np.testing.assert_array_equal(finer["cages"], template["cages"])
    # Its first vertices are the template's: the same rows of H (float32 in the file).
    np.testing.assert_allclose(finer["H"][:m], template["H"], atol=1e-7)
    meshes = template["H"].astype(float) @ template["cages"]
    moved = finer["H"].astype(float) @ template["cages"]
    chord = meshes[:, edges].mean(axis=2)
    length = np.linalg.norm(np.diff(meshes[0][edges], axis=1)[:, 0], axis=1)
    # The limb bends by up to 70 degrees (synth.capture.bending_capsule).
    assert (np.linalg.norm(moved[:, m:] - chord, axis=2) <= chord_bound(70.0) * length).all()
    # The rigs replay it, as the template's do.
    for got in (read_usd_rig(out / "rebind" / "finer" / "cage_rig.usda"),
                read_glb_rig(out / "rebind" / "finer" / "cage_rig.glb")):
        d = np.linalg.norm(got["mesh"] - moved, axis=2)
        assert d.max() < 1e-4 * bbox_diagonal(meshes[0])
    assert (out / "rebind" / "finer" / "cage_animation.usd").stat().st_size > 0

    # A mesh partly outside the cage: one line naming the file and the count.
    shutil.copytree(tmp_path / "results", tmp_path / "kept", copy_function=shutil.copy2)
    proc = snakemake(tmp_path, "--config", f"capture={capture}",
                     "rebind={meshes: [extra/outside.ply]}")
    assert proc.returncode != 0
    log = (tmp_path / "logs" / "synthetic" / "rebind" / "outside.log").read_text()
    outside = capture / "extra" / "outside.ply"
    count = read_mesh(outside)[0].shape[0]
    assert log.strip().splitlines()[-1].startswith(
        f"error: {outside}: 4 of {count} vertices are outside the cage (up to ")
    # The template's results were left as they were.
    assert (tmp_path / "results" / "synthetic" / "summary.json").stat().st_mtime == \
        (tmp_path / "kept" / "synthetic" / "summary.json").stat().st_mtime
    # Settings that name no file inside the capture stop the run before any job.
    for entry, problem in (("../elsewhere.obj", "is outside the capture folder"),
                           ("extra/none.obj", "not found")):
        proc = snakemake(tmp_path, "--config", f"capture={capture}",
                         f"rebind={{meshes: [{entry}]}}", "-n")
        assert proc.returncode != 0 and problem in proc.stderr, proc.stderr[-2000:]
