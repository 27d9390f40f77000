"""The exception types stage scripts print as one line: bad input, and outputs that cannot
be written (a full disk)."""

from __future__ import annotations

import os


class InputError(ValueError):
    """Bad input, reported as ``<file>: <problem>``.

    Parameters
    ----------
    path : str or os.PathLike or None
        The file (or folder) the problem was found in; ``None`` when no file is involved.
    problem : str
        What is wrong, in one sentence, without a trailing full stop.
    """

    def __init__(self, path: str | os.PathLike | None, problem: str):
        self.path = None if path is None else os.fspath(path)
        self.problem = problem
        super().__init__(problem if path is None else f"{self.path}: {problem}")


class OutputError(InputError):
    """An output that cannot be written (no space left, no permission), reported like bad
    input as ``<file>: <problem>``: the user's remedy is equally outside the program."""
