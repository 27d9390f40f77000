"""What every stage script shares: logging, and bad input as one line and exit code 2."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable

from cagetrack.errors import InputError

log = logging.getLogger("cagetrack")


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

