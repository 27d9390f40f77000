"""Tests for the genus of a generated cage: built from a template alone, it keeps apart an
arm that hangs beside the body without touching it, keeps a torus's hole, and stops
with a one-line error naming the file where it cannot keep the template's genus."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cagetrack.cage import gaps as cage_gaps
from cagetrack.cage.build import build_cage, local_clearance
from cagetrack.cage.check import bridged_pairs, check_cage
from cagetrack.cage.contacts import surface_contacts
from cagetrack.cage.topology import surface_topology
from cagetrack.coords.tetmesh import tetrahedralize_cage
from cagetrack.errors import InputError
from cagetrack.geom.distance import signed_distance, winding_number
from cagetrack.io.meshio import write_mesh
from cagetrack.rig.build import build_harmonic_rig
from cagetrack.synth.capture import default_capture
from cagetrack.synth.figures import arm_at_side, torus
from cagetrack.synth.points import PointCloudOptions

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent

# The forearm 0.5 % of the diagonal (6 mm) from the torso, under the wrap ball's 1 % radius.
GAP = 0.005


@pytest.fixture(scope="module")
def arm():
    v, f = arm_at_side(gap=GAP)
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    return v, f, diag


@pytest.fixture(scope="module")
def arm_cage(arm):
    v, f, _ = arm
    return build_cage(v, f, target_vertices=141, path="arm.obj")


def test_the_figure_is_genus_0_and_its_arm_nearly_touches(arm):
    v, f, diag = arm
    assert surface_topology(v, f) == {"components": 1, "euler": 2, "boundaries": 0, "genus": 0}
    pairs, gaps = surface_contacts(v, f, 0.02 * diag)
    np.testing.assert_allclose(gaps.min(), GAP * diag, rtol=1e-6)


def test_a_cage_that_passes_nowhere_joins_the_arm_to_the_body(arm, monkeypatch):
    # The build as it was without surface contacts: the wrap glues the forearm to the
    # torso, a handle the template does not have, and every attempt keeps it.
    v, f, _ = arm
    monkeypatch.setattr(cage_gaps, "surface_contacts",
                        lambda vertices, faces, radius: (np.empty((0, 2), np.int64),
                                                         np.empty(0)))
    with pytest.raises(InputError, match=r"^arm\.obj: the generated cage has genus 1 where "
                                         r"the template has genus 0 \(1 handle too many\)"):
        build_cage(v, f, target_vertices=141, path="arm.obj")


def test_the_cage_passes_between_arm_and_body(arm, arm_cage):
    v, f, diag = arm
    cage_v, cage_f = arm_cage
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert (report["components"], report["genus"]) == (1, 0)
    assert abs(report["vertices"] - 141) <= 14
    # Every template vertex is inside by its clearance, less only across the gap.
    clearance = 0.005 * diag
    local = local_clearance(v, f, None, clearance)
    assert (signed_distance(v, cage_v, cage_f)[0] >= local * (1 - 1e-9)).all()
    assert local.min() < clearance and local.min() >= 0.1 * clearance
    # The segment between every two vertices facing each other across the gap leaves the
    # cage: no pair is bridged.
    pairs, _ = surface_contacts(v, f, 0.02 * diag)
    assert len(pairs) > 100
    assert not bridged_pairs(cage_v, cage_f, v[pairs[:, 0]], v[pairs[:, 1]]).any()


def test_a_rig_builds_from_it(arm, arm_cage):
    v, f, _ = arm
    cage_v, cage_f = arm_cage
    mesh = tetrahedralize_cage(cage_v, cage_f, edge_length=0.02)
    # fTetWild kept the two sheets in the gap apart: its tets fill the cage alone (a
    # thousandth of them may be slivers on the boundary whose centroid falls outside).
    inside = winding_number(mesh.vertices[mesh.tets].mean(axis=1), cage_v, cage_f) > 0.5
    assert inside.mean() > 0.999
    rig = build_harmonic_rig(mesh, cage_v, cage_f, v, f)
    assert rig.checks["template_vertices_outside_tets"] == 0
    assert rig.checks["max_row_sum_error"] < 1e-9                 # a partition of unity
    # Reproduces v exactly when every boundary tet vertex lies on the cage; fTetWild (not
    # reproducible) sometimes leaves a few short of it, as in tests/test_harmonic.py.
    assert rig.checks["linear_precision_error_pct_diag"] < 0.05


def test_a_torus_keeps_its_hole():
    v, f = torus()
    cage_v, cage_f = build_cage(v, f, target_vertices=80, path="torus.obj")
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert (report["components"], report["genus"]) == (1, 1)


def test_an_arm_too_close_to_pass_stops_with_a_line_naming_the_file():
    # 0.2 % of the diagonal (2.5 mm): less than two cage sheets, each a tenth of the
    # clearance from its side and a quarter of it from the other, need.
    v, f = arm_at_side(gap=0.002)
    with pytest.raises(InputError) as caught:
        build_cage(v, f, target_vertices=141, path="near.obj")
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("near.obj: the generated cage has genus 1 where the template "
                              "has genus 0 (1 handle too many): it joins parts")
    # It names places on the forearm's inner side, beside the torso.
    places = [float(y) for y in re.findall(r"at \(0\.15\d, (0\.\d+), -?0\.000\)", message)]
    assert places and all(0.29 < y < 0.64 for y in places)


def test_the_stage_stops_on_the_template_and_writes_nothing(tmp_path):
    # A track capture whose template is the figure with its forearm 0.2 % from the torso.
    cap = default_capture(tmp_path / "cap", frames=2, cameras=2, width=40, height=30,
                          track_from="points", points=PointCloudOptions(points=500)).parent
    write_mesh(cap / "template.obj", *arm_at_side(gap=0.002))
    (tmp_path / "capture.json").write_text(json.dumps({"root": str(cap)}))
    out = tmp_path / "cage"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "prepare_cage.py"),
                           "--capture-json", str(tmp_path / "capture.json"),
                           "--out-cage", str(out / "cage.obj"),
                           "--out-report", str(out / "cage.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"error: {cap / 'template.obj'}: the generated cage has genus 1 "
                           "where the template has genus 0 (1 handle too many)")
    assert not (out / "cage.obj").exists() and not (out / "cage.json").exists()


def test_the_stage_reports_both_genera(tmp_path):
    cap = default_capture(tmp_path / "cap", frames=2, cameras=2, width=40, height=30,
                          track_from="points", points=PointCloudOptions(points=500)).parent
    write_mesh(cap / "template.obj", *torus())
    (tmp_path / "capture.json").write_text(json.dumps({"root": str(cap)}))
    subprocess.run([sys.executable, str(REPO / "stages" / "prepare_cage.py"),
                    "--capture-json", str(tmp_path / "capture.json"),
                    "--settings", '{"vertices": 80}',
                    "--out-cage", str(tmp_path / "cage.obj"),
                    "--out-report", str(tmp_path / "cage.json")], check=True,
                   capture_output=True)
    report = json.loads((tmp_path / "cage.json").read_text())
    assert (report["template_genus"], report["template_components"]) == (1, 1)
    assert (report["genus"], report["components"]) == (1, 1)
