"""Reading one item ahead: the next frame's files load while this one is processed."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

Item = TypeVar("Item")
Result = TypeVar("Result")


def read_ahead(read: Callable[[Item], Result], items: Iterable[Item]) -> Iterator[Result]:
    """``read(item)`` for each item in order, the next one read in a thread meanwhile.

    Reading (file I/O, image decoding, OpenCV) mostly releases the GIL, so it overlaps
    the caller's work on the current item. An exception from ``read`` is raised when its
    item is reached, as if read there; items after it are not read.
    """
    items = iter(items)
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = next((pool.submit(read, item) for item in items), None)
        while pending is not None:
            result = pending.result()
            pending = next((pool.submit(read, item) for item in items), None)
            yield result
