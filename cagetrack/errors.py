"""The one exception type for bad input, so stage scripts can print it as one line."""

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
