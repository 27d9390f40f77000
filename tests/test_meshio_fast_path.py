"""The vectorized fast path for plain OBJ files must agree with the general parser."""

import numpy as np
import pytest

from cagetrack.errors import InputError
from cagetrack.io.meshio import _parse_obj, _parse_plain_obj, face_lines, read_mesh, write_mesh


def plain_obj(seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(50, 3))
    f = rng.integers(0, 50, size=(80, 3))
    text = "".join(f"v {a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in v)
    text += "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f)
    return text, v, f


def test_plain_file_takes_the_fast_path_and_agrees(tmp_path):
    text, v, f = plain_obj()
    fast = _parse_plain_obj(text.encode())
    assert fast is not None
    np.testing.assert_array_equal(fast[0], v)
    np.testing.assert_array_equal(fast[1], f)
    general = _parse_obj(("# a comment sends it down the general path\n" + text).encode())
    np.testing.assert_array_equal(general[0], fast[0])
    np.testing.assert_array_equal(general[1], fast[1])
    write_mesh(tmp_path / "m.obj", v, f)                  # what write_mesh writes is plain
    assert _parse_plain_obj((tmp_path / "m.obj").read_bytes()) is not None
    np.testing.assert_array_equal(read_mesh(tmp_path / "m.obj")[0], v)


@pytest.mark.parametrize("edit", [
    lambda t: t.replace("v ", "v  ", 1),                    # double space
    lambda t: t.replace("f ", "f\t", 1),                    # tab
    lambda t: t.replace("\nf ", "\nvn 0 0 1\nf ", 1),       # another line type
    lambda t: t.replace("\nf ", "\nf 1 2 3 4\nf ", 1),      # a quad
    lambda t: t.replace("\nf ", "\nf 1/1 2/2 3/3\nf ", 1),  # slashes
    lambda t: t + "v 0 0 0\n",                              # a vertex after the faces
    lambda t: t.replace("\nf ", "\nf -1 -2 -3\nf ", 1),     # relative indices
    lambda t: t.replace("\nf ", "\nf 1 2 x\nf ", 1),        # not a number
    lambda t: t.replace("\n", "\n\n", 1),                   # an empty line
    lambda t: t.replace("\nv ", "\nv 1 2\nv 1 2 3 4\nv ", 1),  # 2 and 4 fields balance out
])
def test_anything_else_falls_back_to_the_general_parser(edit):
    assert _parse_plain_obj(edit(plain_obj()[0]).encode()) is None


def test_files_without_a_final_newline_or_faces():
    text, v, _ = plain_obj()
    verts_only = text[:text.index("\nf ") + 1]
    fast = _parse_plain_obj(verts_only.rstrip("\n").encode())
    np.testing.assert_array_equal(fast[0], v)
    assert fast[1].shape == (0, 3)


def test_known_face_lines_give_the_same_mesh_and_the_same_errors(tmp_path):
    text, v, f = plain_obj()
    (tmp_path / "t.obj").write_text(text)
    known = face_lines(tmp_path / "t.obj")
    assert known is not None and known[0] == text[text.index("\nf ") + 1:].encode()
    np.testing.assert_array_equal(known[1], f)
    faces = known[1]
    moved = v + 1.0
    head = "".join(f"v {a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in moved)
    tail = text[text.index("\nf ") + 1:]
    cases = {
        "same": head + tail,                                   # parsed before the faces only
        "comment": "# written elsewhere\n" + head + tail,      # the general parser's head
        "other faces": head + "f 1 2 3\n" + tail,              # a face more: full parse
        "other end": head + tail.replace("f ", "f  ", 1),
        "bad number": head.replace(" ", " x", 1) + tail,
        "no vertices": tail,
        "too few vertices": head[:head.index("\n") + 1] + tail,
    }
    for name, body in cases.items():
        path = tmp_path / f"{name}.obj"
        path.write_text(body)
        try:
            expected = read_mesh(path)
        except InputError as exc:
            with pytest.raises(InputError) as got:
                read_mesh(path, known_faces=known)
            assert str(got.value) == str(exc), name
            continue
        got = read_mesh(path, known_faces=known)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
        assert (got[1] is faces) == (name in ("same", "comment")), name
    for other in ("# not plain\n" + text, text[:text.index("\nf ") + 1]):
        (tmp_path / "o.obj").write_text(other)
        assert face_lines(tmp_path / "o.obj") is None
    assert face_lines(tmp_path / "missing.obj") is None
