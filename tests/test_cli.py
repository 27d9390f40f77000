import argparse
import platform
import sys
from pathlib import Path

import pytest

from cagetrack.cli import keep_freed_memory, run


@pytest.mark.parametrize("name, exists, problem", [
    ("nowhere", False, "no such file or directory"), ("a_file", True, "not a directory")])
def test_a_missing_or_wrong_kind_of_path_is_one_line_naming_it(tmp_path, capsys, name,
                                                               exists, problem):
    path = tmp_path / name
    if exists:
        path.write_text("")
    parser = argparse.ArgumentParser(prog="listing")
    parser.add_argument("--folder", type=Path)

    def main(args):
        list(args.folder.iterdir())

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", ["listing", "--folder", str(path)])
        with pytest.raises(SystemExit) as exit_:
            run(main, parser)
    assert exit_.value.code == 2
    assert capsys.readouterr().err == f"error: {path}: {problem}\n"


def test_an_os_error_without_a_path_is_not_taken_for_bad_input(monkeypatch):
    parser = argparse.ArgumentParser(prog="broken")
    monkeypatch.setattr(sys, "argv", ["broken"])

    def main(args):
        raise PermissionError("a bug, not an input")

    with pytest.raises(PermissionError, match="a bug"):
        run(main, parser)


def test_keeping_freed_memory_takes_on_glibc():
    assert keep_freed_memory() == (platform.libc_ver()[0] == "glibc")
