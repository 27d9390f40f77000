import os

import pytest

from cagetrack.io.atomic import atomic_path, write_text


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
