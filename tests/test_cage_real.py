"""The generated cage of real templates, as track mode builds it (from the template
alone), skipped where the data (../shared/data/crane, pdance) is absent: the first
frames, frames where the limbs touch the body most, and one where they touch too closely
for the cage to pass, which stops with the line naming the file."""

from pathlib import Path

import numpy as np
import pytest

from cagetrack.cage.build import build_cage
from cagetrack.cage.check import check_cage
from cagetrack.cage.motion import limb_contacts
from cagetrack.cage.topology import surface_topology
from cagetrack.errors import InputError
from cagetrack.io.meshio import read_mesh

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not (DATA / "crane").is_dir() or not (DATA / "pdance").is_dir(),
                                 reason="crane and pdance data not available")]


def mesh(name, frame):
    path = DATA / name / "meshes" / f"mesh_{frame:04d}.obj"
    return (*read_mesh(path), path)


# The first frames, and frames whose limbs touch the body most (limb_contacts over every
# frame: crane 86 most of all, the legs together; pdance 193, where the cage built
# without contacts had genus 3).
@pytest.mark.parametrize("name,frame", [("crane", 0), ("pdance", 0), ("crane", 86),
                                        ("pdance", 193)])
def test_a_track_mode_cage_keeps_the_template_genus(name, frame):
    v, f, path = mesh(name, frame)
    cage_v, cage_f = build_cage(v, f, target_vertices=141, path=path)
    report = check_cage(cage_v, cage_f, model_vertices=v)
    template = surface_topology(v, f)
    assert (template["components"], template["genus"]) == (1, 0)
    assert (report["components"], report["genus"]) == (1, 0)


def test_the_contact_frames_touch_where_the_first_do_not():
    # Counted against each other: pairs closer than 2 % of the diagonal in one frame and
    # more than 8 % apart in the other.
    for name, frame in (("crane", 86), ("pdance", 193), ("pdance", 139)):
        counts = limb_contacts(np.stack([mesh(name, k)[0] for k in (0, frame)]))
        assert counts[0] == 0 < counts[1]


def test_a_hand_too_close_to_the_body_stops_the_build():
    # pdance 139: a hand 1.9 mm (0.08 % of the diagonal) from the body, too close for two
    # cage sheets; without surface contacts the cage had genus 1 and nothing said so.
    v, f, path = mesh("pdance", 139)
    with pytest.raises(InputError) as caught:
        build_cage(v, f, target_vertices=141, path=path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: the generated cage has genus 1 where the template "
                              "has genus 0 (1 handle too many): it joins parts")
    assert "vertices 410 and 6003, 0.00186 apart at (0.436, 1.116, 0.046)" in message
