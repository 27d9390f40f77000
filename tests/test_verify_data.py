"""stages/verify_data.py: a data folder against its entry in data_manifest.yaml."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cagetrack.io.manifest import load_manifest
from cagetrack.synth.capture import default_capture

REPO = Path(__file__).resolve().parent.parent
MANIFEST = REPO / "data_manifest.yaml"


def verify_data(*args):
    return subprocess.run([sys.executable, str(REPO / "stages" / "verify_data.py"),
                           *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """The embedded capture as the workflow makes it: its entry is in the manifest."""
    return default_capture(tmp_path_factory.mktemp("data") / "capture").parent


def test_a_matching_folder_passes_and_print_gives_its_entry(synthetic):
    proc = verify_data("synthetic", synthetic)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"{synthetic}: matches synthetic in data_manifest.yaml\n"
    printed = verify_data("synthetic", synthetic, "--print").stdout
    entry = MANIFEST.read_text()
    for line in printed.splitlines():        # the manifest's own lines, as they stand
        key, value = line.lstrip("- ").split(": ", 1)
        assert f"{key}: {value.strip(chr(39))}" in entry, line


def test_a_changed_file_and_a_missing_one_are_named(synthetic, tmp_path):
    folder = tmp_path / "capture"
    shutil.copytree(synthetic, folder)
    mesh = folder / "meshes" / "mesh_0002.obj"
    mesh.write_text(mesh.read_text().replace("v ", "v  ", 1))
    proc = verify_data("synthetic", folder)
    assert proc.returncode == 1 and proc.stdout == ""
    want = load_manifest(MANIFEST)["synthetic"]["files"][0]
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"{folder}: {want['pattern']}: checksum ")
    assert line.endswith(f"… differs from {want['sha256'][:12]}…")
    (folder / "cameras.yaml").unlink()
    lines = verify_data("synthetic", folder).stderr.splitlines()
    assert lines[1] == f"{folder}: cameras.yaml: 0 files, expected 1"


def test_an_unknown_dataset_or_folder_is_one_line(synthetic, tmp_path):
    proc = verify_data("nosuch", synthetic)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == (
        f"error: {MANIFEST}: no dataset named 'nosuch' (known: "
        f"{', '.join(load_manifest(MANIFEST))})")
    proc = verify_data("synthetic", tmp_path / "absent")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == f"error: {tmp_path / 'absent'}: not a folder"
