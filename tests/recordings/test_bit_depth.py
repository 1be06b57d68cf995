"""Readers say what bit depth a stream was decoded from: 8-bit thermal carries no temperature."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uwlpd.recordings.cdr import ImageHeader
from uwlpd.recordings.decode import COMPRESSED, IMAGE, decode_stream


@pytest.mark.parametrize(("encoding", "dtype"), [("mono8", np.uint8), ("mono16", np.uint16)])
def test_raw_images_keep_their_decoded_dtype(encoding: str, dtype: type) -> None:
    pixels = np.array([[0, 200, 255], [7, 8, 9]], dtype)
    message = ImageHeader(5, 2, 3, encoding, False, 3 * pixels.itemsize, memoryview(pixels.tobytes()))
    stream = decode_stream("thermal", "/thermal", IMAGE, [message], "test.mcap")
    assert stream.source_dtype == np.dtype(dtype).name
    assert stream.frames.dtype == np.uint16  # counts are always stored as uint16
    np.testing.assert_array_equal(stream.frames[0], pixels)


def test_compressed_8bit_png_is_known_as_8bit() -> None:
    pixels = np.array([[0, 128, 255]], np.uint8)
    png = cv2.imencode(".png", pixels)[1].tobytes()
    message = ImageHeader(5, 0, 0, "mono8; png compressed", False, 0, memoryview(png))
    stream = decode_stream("thermal", "/thermal", COMPRESSED, [message], "test.mcap")
    assert stream.source_dtype == "uint8" and stream.frames.dtype == np.uint16
