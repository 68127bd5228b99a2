"""Raw image buffer <-> BGR array conversion (what the localiser node does with Image msgs)."""

from __future__ import annotations

import numpy as np
import pytest

from hierplan.vision import ImageError, image_from_buffer, image_to_buffer


def sample() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (6, 5, 3), dtype=np.uint8)


def test_round_trip_bgr8() -> None:
    img = sample()
    enc, w, h, step, data = image_to_buffer(img)
    assert (enc, w, h, step) == ("bgr8", 5, 6, 15)
    np.testing.assert_array_equal(image_from_buffer(enc, w, h, step, data), img)


def test_other_encodings_and_padding() -> None:
    img = sample()
    rgb = img[:, :, ::-1].copy()
    np.testing.assert_array_equal(image_from_buffer("rgb8", 5, 6, 15, rgb.tobytes()), img)
    padded = np.zeros((6, 20), np.uint8)
    padded[:, :15] = img.reshape(6, 15)
    np.testing.assert_array_equal(image_from_buffer("bgr8", 5, 6, 20, padded.tobytes()), img)
    bgra = np.concatenate([img, np.full((6, 5, 1), 255, np.uint8)], axis=2)
    np.testing.assert_array_equal(image_from_buffer("bgra8", 5, 6, 20, bgra.tobytes()), img)
    mono = img[:, :, 1].copy()
    out = image_from_buffer("mono8", 5, 6, 5, list(mono.tobytes()))
    assert out.shape == (6, 5, 3)
    np.testing.assert_array_equal(out[:, :, 2], mono)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("16UC1", 5, 6, 10, bytes(60)), "unsupported image encoding '16UC1'"),
        (("bgr8", 0, 6, 15, b""), "empty image"),
        (("bgr8", 5, 6, 12, bytes(72)), "row step 12 < width 5"),
        (("bgr8", 5, 6, 15, bytes(89)), "89 bytes, expected step 15 x height 6 = 90"),
    ],
)
def test_bad_buffers(args: tuple[str, int, int, int, bytes], match: str) -> None:
    with pytest.raises(ImageError, match=match):
        image_from_buffer(*args)


def test_bad_arrays() -> None:
    with pytest.raises(ImageError, match="expected 3 channels"):
        image_to_buffer(np.zeros((2, 2, 4), np.uint8))
    with pytest.raises(ImageError, match="uint8 BGR"):
        image_to_buffer(np.zeros((2, 2), np.uint8))
