"""What every stage script shares: argument parsing, logging, one-line errors."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections.abc import Callable

from cagetrack.atomic import write_text
from cagetrack.errors import InputError

log = logging.getLogger("cagetrack")


def parse_frames(text: str) -> list[int]:
    """``"0-24"`` -> [0, ..., 24]; ``"3"`` -> [3]; ``"1,4,7"`` -> [1, 4, 7]."""
    frames: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        frames += list(range(int(lo), int(hi or lo) + 1))
    return frames


def run(main: Callable[[argparse.Namespace], None], parser: argparse.ArgumentParser) -> None:
    """Parse arguments, run ``main``, and turn bad input into one line and exit code 2."""
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    start = time.perf_counter()
    try:
        main(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    log.info("%s done in %.2f s", parser.prog, time.perf_counter() - start)


def write_json(path, value) -> None:
    """Write a JSON document atomically, indented for people."""
    write_text(path, json.dumps(value, indent=2, sort_keys=False) + "\n")


def read_json(path) -> dict:
    """Read a JSON document, with a one-line error naming the file."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(path, f"cannot read JSON ({exc})") from None
