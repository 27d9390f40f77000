import threading

import pytest

from cagetrack.io.ahead import read_ahead


def test_results_in_order_with_the_next_item_read_meanwhile():
    started = []
    release = threading.Event()

    def read(item):
        started.append(item)
        if item == 1:
            release.wait(5)           # item 1 is read while the caller holds item 0
        return item * 10

    out = []
    for result in read_ahead(read, range(4)):
        if result == 0:
            # The next item is being read before the caller asks for it.
            for _ in range(500):
                if 1 in started:
                    break
                threading.Event().wait(0.01)
            assert started[:2] == [0, 1]
            release.set()
        out.append(result)
    assert out == [0, 10, 20, 30]


def test_an_error_is_raised_at_its_item_and_stops_reading():
    read = []

    def reader(item):
        read.append(item)
        if item == 2:
            raise ValueError("bad file 2")
        return item

    got = []
    with pytest.raises(ValueError, match="bad file 2"):
        for result in read_ahead(reader, range(6)):
            got.append(result)
    assert got == [0, 1]
    assert read == [0, 1, 2]          # nothing after the bad one


def test_no_items():
    assert list(read_ahead(lambda item: item, [])) == []
