"""The data manifest (``data_manifest.yaml``): captures and datasets the workflow knows,
with file counts and sha256 checksums, and the check of a folder against its entry."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from cagetrack.errors import InputError
from cagetrack.io.yamlio import load_yaml


def sha256(path: str | os.PathLike, *, block: int = 1 << 20) -> str:
    """Hex sha256 of a file, read in blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(block):
            h.update(chunk)
    return h.hexdigest()


def folder_digest(folder: str | os.PathLike, pattern: str) -> tuple[int, str]:
    """``(count, sha256)`` of the files under ``folder`` matching ``pattern``.

    The digest is the sha256 of the sorted lines ``<sha256>  <relative path>``, so it
    changes when any file, name or count does, and not with the order of a listing.
    """
    folder = Path(folder)
    files = sorted(p for p in folder.glob(pattern) if p.is_file())
    lines = "".join(f"{sha256(p)}  {p.relative_to(folder).as_posix()}\n" for p in files)
    return len(files), hashlib.sha256(lines.encode()).hexdigest()


def load_manifest(path: str | os.PathLike) -> dict:
    """The entries of a data manifest, keyed by name."""
    with open(path, encoding="utf-8") as fh:
        doc = load_yaml(fh)
    return {entry["name"]: entry for entry in doc["datasets"]}


def verify(folder: str | os.PathLike, entry: dict) -> list[str]:
    """Problems of ``folder`` against a manifest entry (empty when it matches).

    Each entry lists ``files``: groups with a glob ``pattern``, the expected ``count``
    and ``sha256`` (see :func:`folder_digest`).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "not a folder")
    problems = []
    for group in entry["files"]:
        count, digest = folder_digest(folder, group["pattern"])
        if count != group["count"]:
            problems.append(f"{group['pattern']}: {count} files, expected {group['count']}")
        elif digest != group["sha256"]:
            problems.append(f"{group['pattern']}: checksum {digest[:12]}… differs from "
                            f"{group['sha256'][:12]}…")
    return problems
