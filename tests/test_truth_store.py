"""The checked ground truth's file (cagetrack.capture.truth_store) and the stage that
writes it (stages/check_truth.py)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cagetrack.capture.truth_store import read_truth, write_truth
from cagetrack.errors import InputError

REPO = Path(__file__).resolve().parent.parent


def test_frames_read_back_as_written_in_any_order(tmp_path):
    meshes = np.random.default_rng(0).standard_normal((4, 7, 3))
    path = tmp_path / "truth.h5"
    write_truth(path, [10, 12, 14, 16], iter(meshes), 7)
    np.testing.assert_array_equal(read_truth(path), meshes)
    np.testing.assert_array_equal(read_truth(path, [16, 10, 16]), meshes[[3, 0, 3]])
    with pytest.raises(InputError, match="truth.h5: has no frame 11"):
        read_truth(path, [10, 11])


def test_a_short_sequence_writes_no_file(tmp_path):
    path = tmp_path / "truth.h5"
    with pytest.raises(ValueError, match="2 meshes for 3 frames"):
        write_truth(path, [0, 1, 2], iter(np.zeros((2, 5, 3))), 5)
    assert not path.exists()


def test_the_stage_writes_the_capture_s_ground_truth(tmp_path):
    from cagetrack.capture.folder import load_capture
    from cagetrack.synth.capture import default_capture

    capture = load_capture(default_capture(tmp_path / "cap", track_from="points").parent)
    info = tmp_path / "capture.json"
    info.write_text(f'{{"root": "{capture.root}"}}')
    out = tmp_path / "ground_truth.h5"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "check_truth.py"),
                           "--capture-json", str(info), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    truth = read_truth(out)
    want = np.stack([capture.read_truth(f, expect_vertices=truth.shape[1])
                     for f in capture.frames])
    np.testing.assert_array_equal(truth, want)


def test_a_capture_s_truths_read_together_are_each_frame_s(tmp_path):
    # Frames after the first are parsed only before its face lines when they end in
    # them: the same positions, also for a frame whose faces are written otherwise.
    from cagetrack.capture.folder import load_capture
    from cagetrack.io.meshio import face_lines, read_mesh, write_mesh
    from cagetrack.synth.capture import default_capture

    capture = load_capture(default_capture(tmp_path / "cap").parent)
    frames = capture.frames
    assert face_lines(capture.truth_path(frames[0])) is not None
    m = read_mesh(capture.truth_path(frames[0]))[0].shape[0]
    vertices, faces = read_mesh(capture.truth_path(frames[2]))
    write_mesh(capture.truth_path(frames[2]), vertices, faces[::-1])
    want = np.stack([capture.read_truth(f, expect_vertices=m) for f in frames])
    np.testing.assert_array_equal(capture.read_truths(frames, expect_vertices=m), want)
    np.testing.assert_array_equal(capture.read_truths(frames[3:1:-1], expect_vertices=m),
                                  want[3:1:-1])
    assert capture.read_truths([], expect_vertices=m).shape == (0, m, 3)
    with pytest.raises(InputError, match="vertices, the template has"):
        capture.read_truths(frames, expect_vertices=m + 1)
