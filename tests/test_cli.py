import argparse

import pytest

from cagetrack.cli import number_or_auto


def test_number_or_auto_takes_the_word_or_a_number_in_bounds():
    weight, share = number_or_auto(0.0), number_or_auto(0.0, 1.0)
    assert weight("auto") == "auto" and weight("12.5") == 12.5 and share("1") == 1.0
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be >= 0 or 'auto', got -1"):
        weight("-1")
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be in \[0, 1\] or 'auto'"):
        share("1.5")
    with pytest.raises(ValueError):
        share("half")
