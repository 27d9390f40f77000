import numpy as np
import pytest

from cagetrack.errors import InputError
from cagetrack.io.images import read_image, read_mask, write_image


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_8_bit_round_trip(tmp_path, rng, suffix):
    pixels = rng.integers(0, 256, size=(10, 12, 3), dtype=np.uint8)
    path = tmp_path / f"a{suffix}"
    write_image(path, pixels)
    back = read_image(path, expect_size=(12, 10))
    assert back.dtype == np.float32 and back.shape == (10, 12, 3)
    np.testing.assert_array_equal(np.round(back * 255), pixels)
    assert list(tmp_path.iterdir()) == [path]  # atomic: no temporary left behind


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_16_bit_round_trip(tmp_path, rng, suffix):
    pixels = rng.integers(0, 65536, size=(7, 5, 3), dtype=np.uint16)
    write_image(tmp_path / f"a{suffix}", pixels)
    back = read_image(tmp_path / f"a{suffix}")
    np.testing.assert_array_equal(np.round(back.astype(np.float64) * 65535), pixels)


@pytest.mark.parametrize("stored", [np.uint8, np.uint16, np.float32])
def test_8_bit_reads_are_the_float_reads_rounded(tmp_path, rng, stored):
    pixels = rng.random((6, 7, 3)).astype(np.float32)
    if stored != np.float32:
        pixels = np.round(pixels * np.iinfo(stored).max).astype(stored)
    path = tmp_path / ("a.exr" if stored == np.float32 else "a.png")
    write_image(path, pixels)
    back = read_image(path, dtype=np.uint8)
    assert back.dtype == np.uint8 and back.shape == (6, 7, 3)
    np.testing.assert_array_equal(back, np.round(read_image(path) * 255))
    np.testing.assert_array_equal(read_image(path, dtype="uint8"), back)
    with pytest.raises(ValueError, match="dtype must be float32 or uint8"):
        read_image(path, dtype=np.uint16)


def test_exr_float_round_trip_is_exact(tmp_path, rng):
    pixels = rng.random((6, 9, 3), dtype=np.float32)
    write_image(tmp_path / "a.exr", pixels)
    np.testing.assert_array_equal(read_image(tmp_path / "a.exr"), pixels)


def test_exr_values_are_clipped_to_unit_range(tmp_path):
    write_image(tmp_path / "hdr.exr", np.array([[[-0.5, 0.5, 4.0]]], dtype=np.float32))
    np.testing.assert_array_equal(read_image(tmp_path / "hdr.exr"), [[[0.0, 0.5, 1.0]]])


def test_float_to_png_is_quantised_to_8_bit(tmp_path, rng):
    pixels = rng.random((4, 4, 3))
    write_image(tmp_path / "f.png", pixels)
    np.testing.assert_allclose(read_image(tmp_path / "f.png"), np.round(pixels * 255) / 255,
                               atol=1e-6)


def test_jpeg_is_lossy_but_close(tmp_path):
    pixels = np.full((16, 16, 3), 0.5)
    write_image(tmp_path / "a.jpg", pixels)
    np.testing.assert_allclose(read_image(tmp_path / "a.jpg"), 0.5, atol=2 / 255)


def test_grey_and_alpha_channels(tmp_path, rng):
    grey = rng.integers(0, 256, size=(3, 4), dtype=np.uint8)
    write_image(tmp_path / "g.png", grey)
    assert read_image(tmp_path / "g.png").shape == (3, 4, 1)
    rgba = rng.integers(0, 256, size=(3, 4, 4), dtype=np.uint8)
    write_image(tmp_path / "rgba.png", rgba)
    back = read_image(tmp_path / "rgba.png")
    np.testing.assert_array_equal(np.round(back * 255), rgba[:, :, :3])  # alpha dropped


def test_mask_round_trip(tmp_path, rng):
    mask = rng.random((9, 11)) > 0.5
    write_image(tmp_path / "m.png", mask)
    np.testing.assert_array_equal(np.round(read_image(tmp_path / "m.png")[:, :, 0] * 255),
                                  mask * 255)
    np.testing.assert_array_equal(read_mask(tmp_path / "m.png", expect_size=(11, 9)), mask)


def test_mask_threshold(tmp_path):
    write_image(tmp_path / "m.png", np.array([[0, 100, 200]], dtype=np.uint8))
    np.testing.assert_array_equal(read_mask(tmp_path / "m.png", threshold=0.5),
                                  [[False, False, True]])
    np.testing.assert_array_equal(read_mask(tmp_path / "m.png", threshold=0.3),
                                  [[False, True, True]])


def test_wrong_size_names_file_and_sizes(tmp_path):
    write_image(tmp_path / "cam0.png", np.zeros((10, 12), np.uint8))
    with pytest.raises(InputError, match=r"cam0\.png: image is 12x10, expected 12x11$"):
        read_image(tmp_path / "cam0.png", expect_size=(12, 11))
    with pytest.raises(InputError, match="image is 12x10, expected 10x10"):
        read_mask(tmp_path / "cam0.png", expect_size=(10, 10))


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(InputError, match=r"nope\.png: image file not found"):
        read_image(tmp_path / "nope.png")
    (tmp_path / "bad.png").write_bytes(b"definitely not a png")
    with pytest.raises(InputError, match=r"bad\.png: cannot read image \(.+\)$") as info:
        read_image(tmp_path / "bad.png")
    assert "\n" not in str(info.value)
    write_image(tmp_path / "ok.png", np.zeros((50, 50, 3), np.uint8))
    data = (tmp_path / "ok.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[:len(data) // 2])
    with pytest.raises(InputError, match=r"cut\.png: cannot read image") as info:
        read_image(tmp_path / "cut.png")
    assert "\n" not in str(info.value)


def test_write_rejects_bad_input_and_leaves_nothing(tmp_path):
    with pytest.raises(ValueError, match=r"got \(2, 3, 5\)"):
        write_image(tmp_path / "a.png", np.zeros((2, 3, 5), np.uint8))
    with pytest.raises(ValueError, match="dtype must be .* got int64"):
        write_image(tmp_path / "a.png", np.zeros((2, 3), np.int64))
    with pytest.raises(ValueError, match="cannot write image"):
        write_image(tmp_path / "a.unknownformat", np.zeros((2, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []
