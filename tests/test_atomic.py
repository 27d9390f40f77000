import errno
import os
from pathlib import Path

import pytest

from cagetrack.errors import OutputError
from cagetrack.io.atomic import atomic_path, write_bytes, write_text


def test_replaces_only_on_success_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "out.txt"
    write_text(path, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(path) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_keeps_suffix_and_gets_default_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "sub" / "img.png") as tmp:
            assert tmp.suffix == ".png" and tmp.parent == tmp_path / "sub"
            tmp.write_bytes(b"x")
    finally:
        os.umask(mask)
    assert (tmp_path / "sub" / "img.png").stat().st_mode & 0o777 == 0o644


def test_a_full_disk_is_one_clear_error(tmp_path, monkeypatch):
    """ENOSPC from any writer becomes an OutputError naming the file; nothing is left."""

    def full(self, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_bytes", full)
    with pytest.raises(OutputError, match=r"out\.bin: no space left on the device \("):
        write_bytes(tmp_path / "out.bin", b"x")
    assert list(tmp_path.iterdir()) == []


def test_a_library_reporting_a_full_disk_in_its_message_is_recognized(tmp_path):
    with pytest.raises(OutputError, match="no space left"):
        with atomic_path(tmp_path / "x.h5"):
            raise RuntimeError("Can't write data (file write failed: errno = 28, error "
                               "message = 'No space left on device')")
    assert list(tmp_path.iterdir()) == []


def test_a_killed_writers_leftover_is_removed_by_the_next_write(tmp_path):
    """A SIGKILL skips the cleanup: the next write of the same output drops the orphan
    (and only its own: another output's temporary file stays)."""
    orphan = tmp_path / ".rig.ab12cd34.tmp.h5"
    other = tmp_path / ".cages.ab12cd34.tmp.h5"
    orphan.write_bytes(b"half")
    other.write_bytes(b"half")
    write_bytes(tmp_path / "rig.h5", b"whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".cages.ab12cd34.tmp.h5", "rig.h5"]
