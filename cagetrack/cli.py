"""What every stage script shares: logging, and bad input as one line and exit code 2;
and a memory setting for the numpy-heavy ones."""

from __future__ import annotations

import argparse
import ctypes
import logging
import sys
import time
from collections.abc import Callable

from cagetrack.errors import InputError

log = logging.getLogger("cagetrack")

# glibc's mallopt parameters (malloc.h) and the values keep_freed_memory sets: arrays up
# to the largest mmap threshold glibc allows (32 MB) come from the heap, and up to 256 MB
# of freed heap stays mapped.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD = 32 << 20
_TRIM_THRESHOLD = 256 << 20


def keep_freed_memory() -> bool:
    """Have glibc's malloc reuse freed memory instead of handing it back to the system.

    By default glibc maps an array above a threshold afresh at each allocation and
    unmaps it when freed, and gives back the free top of the heap: a loop that makes and
    drops many arrays of 0.1 to 30 MB (numpy temporaries) then takes a page fault for
    every page of every array. The results do not change; the memory freed after the
    peak is kept until exit. Returns whether the setting took (False off glibc).
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD))


def run(main: Callable[[argparse.Namespace], None], parser: argparse.ArgumentParser) -> None:
    """Parse arguments, run ``main``, and turn bad input into one line and exit code 2:
    an :class:`InputError`, or a path named on the command line that is missing, of the
    wrong kind (a file for a folder) or not readable."""
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    start = time.perf_counter()
    try:
        main(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError, PermissionError) as exc:
        if exc.filename is None:
            raise
        problem = (exc.strerror or type(exc).__name__).lower()
        print(f"error: {InputError(exc.filename, problem)}", file=sys.stderr)
        sys.exit(2)
    log.info("%s done in %.2f s", parser.prog, time.perf_counter() - start)

