"""Atomic file output: write to a temporary file beside the target, then rename.

An interrupted job therefore never leaves a half-written file under the final name, and
Snakemake (or a rerun) sees either the complete old output or none.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from cagetrack.errors import OutputError

# Errors that mean the device is full, whichever library saw them first (h5py and
# OpenImageIO report them in the message, not always as errno).
_FULL = (errno.ENOSPC, errno.EDQUOT)
_FULL_TEXT = ("No space left on device", "Disk quota exceeded")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto ``path`` on success.

    The temporary name keeps the target's suffix, so libraries that pick a format from the
    extension (OpenImageIO, OpenCV, h5py) behave as for the real name. On an exception the
    temporary file is removed and the target is left untouched.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # A writer killed by a signal never reaches the cleanup below: drop what it left.
        # One job writes a given output at a time (Snakemake's lock), so none is live.
        for stale in path.parent.glob(f".{glob.escape(path.stem)}.{'?' * 8}"
                                      f".tmp{glob.escape(path.suffix)}"):
            stale.unlink(missing_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}",
                                   dir=path.parent)
        os.close(fd)
        tmp = Path(tmp)
        yield tmp
        # mkstemp makes the file private (0600); give it the permissions of any new file.
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        if is_disk_full(exc):
            raise OutputError(path, f"no space left on the device "
                                    f"({_free_mb(path.parent)} MB free in {path.parent})"
                              ) from None
        raise


def is_disk_full(exc: BaseException) -> bool:
    """Whether an exception (of any library) reports a full device or quota."""
    return (getattr(exc, "errno", None) in _FULL
            or any(text in str(exc) for text in _FULL_TEXT))


def _free_mb(folder: Path) -> str:
    try:
        return f"{shutil.disk_usage(folder).free / 1e6:.1f}"
    except OSError:
        return "?"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))
