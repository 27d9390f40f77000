"""Frame lists: evenly spaced picks, chunks and their text form."""

import numpy as np
import pytest

from cagetrack.capture.frames import (
    chunked,
    evenly_spaced,
    evenly_spaced_indices,
    format_frames,
    parse_frames,
)


def test_evenly_spaced_by_hand():
    assert evenly_spaced(range(10, 20), 4) == [10, 13, 16, 19]
    assert evenly_spaced([3, 5], 8) == [3, 5]
    assert evenly_spaced(range(100), 1) == [0]
    assert evenly_spaced([0, 2, 4, 6, 8], 3) == [0, 4, 8]
    with pytest.raises(ValueError):
        evenly_spaced(range(5), 0)


def test_evenly_spaced_indices_are_bounded_and_cover_the_ends():
    picks = evenly_spaced_indices(175, 35)
    assert picks.size == 35 and picks[0] == 0 and picks[-1] == 174
    assert np.all(np.diff(picks) > 0)
    np.testing.assert_array_equal(evenly_spaced_indices(5, 35), np.arange(5))


@pytest.mark.parametrize("frames", [[0, 1, 2, 5], [0, 2, 4], [7], list(range(30)),
                                    [1, 2, 4, 5, 6, 10]])
def test_format_and_parse_round_trip(frames):
    assert parse_frames(format_frames(frames)) == frames


def test_format_is_compact():
    assert format_frames([0, 1, 2, 5]) == "0-2,5"
    assert format_frames(range(25)) == "0-24"


def test_chunks_keep_gaps_and_steps():
    assert chunked([0, 2, 4, 6, 8], 2) == [[0, 2], [4, 6], [8]]
    assert sum(chunked(range(7), 3), []) == list(range(7))
    with pytest.raises(ValueError):
        chunked([1], 0)
