"""The jobs' memory and time requests (cagetrack.resources) from the cost model."""

import math
import re
from pathlib import Path

import pytest

from cagetrack import resources

RULES = ["prepare_cage", "tetrahedralize", "rig", "plan_fit", "accuracy_curve", "fit",
         "regenerate", "score", "export", "rebind", "report", "player_pictures", "player",
         "track"]


def test_every_rule_of_the_workflow_has_a_cost():
    rules = Path(__file__).resolve().parent.parent / "rules"
    used = {name for smk in rules.glob("*.smk")
            for name in re.findall(r'mem_mb\("(\w+)"', smk.read_text(encoding="utf-8"))}
    assert used == set(RULES) == set(resources.model()["rules"])


def test_reference_job_by_hand():
    ref = resources.reference_sizes()
    # score on the reference chunk: 161 MB + 11.1 kB x 10002 vertices + 2.1 MB x 15.36 Mpx.
    estimate = 161 + 11.1 * 10002 / 1e3 + 2.1 * 15.36
    assert resources.mem_mb("score", ref, 1, chunk=True) == 150 + 100 * math.ceil(
        1.5 * estimate / 100)
    # Each retry asks 1.5 times more.
    assert resources.mem_mb("score", ref, 2, chunk=True) == 150 + 100 * math.ceil(
        1.5 ** 2 * estimate / 100)
    # player: 30 s x 3 on the reference, in whole minutes (10 times the frames: above the
    # floor).
    longer = dict(ref, frames=10 * ref["frames"])
    assert resources.runtime("player", longer, chunk=False) == math.ceil(3 * 30 * 10 / 60)
    # Short jobs get the floor.
    assert resources.runtime("rig", ref, chunk=False) == resources.model()["min_runtime"]


def test_growth_is_proportional_to_the_sizes():
    ref = resources.reference_sizes()
    big = dict(ref, vertices=4 * ref["vertices"], cage=2 * ref["cage"])
    # rig: 3x1.1 s x 4 (vertices) x 2 (cage) = 26.4 s: still the 5 min floor; 30x more of
    # both is 3 x 1.1 x 30 x 30 / 60 = 49.5 -> 50 min.
    huge = dict(ref, vertices=30 * ref["vertices"], cage=30 * ref["cage"])
    assert resources.runtime("rig", huge, chunk=False) == 50
    # rig memory: 8.5 kB a vertex, times the cage's ratio.
    growth = 8.5 * big["vertices"] / 1e3 * 2
    assert resources.mem_mb("rig", big, 1, chunk=False) == 150 + 100 * math.ceil(
        1.5 * (137 + growth) / 100)


@pytest.mark.parametrize("chunk,frames", [(True, 25), (False, 175)])
def test_job_frames_are_compared_with_the_same_kind_of_job(chunk, frames):
    # A chunk of 25 frames and a whole sequence of 175 both cost what the reference's did;
    # twice the frames, twice the growth.
    ref = resources.reference_sizes()
    same = dict(ref, job_frames=frames)
    double = dict(ref, job_frames=2 * frames)
    base = resources.model()["rules"]["fit"]["memory"]["base_mb"]
    growth = 1.1 * ref["vertices"] / 1e3
    assert resources.mem_mb("fit", same, 1, chunk=chunk) == 150 + 100 * math.ceil(
        1.5 * (base + growth) / 100)
    assert resources.mem_mb("fit", double, 1, chunk=chunk) == 150 + 100 * math.ceil(
        1.5 * (base + 2 * growth) / 100)


def test_the_larger_ratio_of_two_sizes():
    ref = resources.reference_sizes()
    # report's time grows with frames|megapixels: 10x the frames, 2x the pixels -> 10x.
    size = dict(ref, frames=10 * ref["frames"], megapixels=2 * ref["megapixels"])
    assert resources.runtime("report", size, chunk=False) == max(5, math.ceil(3 * 2.1 * 10 / 60))
    size = dict(ref, frames=2 * ref["frames"], megapixels=400 * ref["megapixels"])
    assert resources.runtime("report", size, chunk=False) == math.ceil(3 * 2.1 * 400 / 60)
