"""Conversion between raw image buffers (as in ``sensor_msgs/Image``) and BGR numpy arrays.

ROS-free on purpose (the node passes the message fields), so that every bad-input branch is
unit-tested here. Supported encodings: ``bgr8`` (native), ``rgb8``, ``bgra8``, ``rgba8`` and
``mono8`` (converted to BGR).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hierplan.vision.errors import ImageError

__all__ = ["ENCODINGS", "image_from_buffer", "image_to_buffer"]

ImageU8 = NDArray[np.uint8]

#: Encoding -> number of 8-bit channels.
ENCODINGS = {"bgr8": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4, "mono8": 1}


def image_from_buffer(
    encoding: str, width: int, height: int, step: int, data: Any, is_bigendian: int = 0
) -> ImageU8:
    """A BGR uint8 ``height x width x 3`` array from raw image fields (a copy).

    Raises:
        ImageError: unsupported encoding, zero size, a row ``step`` too short for the width,
            or a buffer whose length does not match ``step * height``.
    """
    del is_bigendian  # 8-bit encodings only: byte order does not matter
    channels = ENCODINGS.get(encoding)
    if channels is None:
        raise ImageError(
            f"unsupported image encoding {encoding!r}; expected one of {', '.join(ENCODINGS)}"
        )
    if width <= 0 or height <= 0:
        raise ImageError(f"empty image: {width} x {height}")
    if step < width * channels:
        raise ImageError(f"row step {step} < width {width} x {channels} channels")
    buf = np.frombuffer(bytes(data) if not isinstance(data, bytes | memoryview) else data, np.uint8)
    if buf.size != step * height:
        raise ImageError(
            f"image data has {buf.size} bytes, expected step {step} x height {height} = "
            f"{step * height}"
        )
    rows = buf.reshape(height, step)[:, : width * channels]
    img = rows.reshape(height, width, channels)
    if encoding == "bgr8":
        return np.ascontiguousarray(img)
    code = {
        "rgb8": cv2.COLOR_RGB2BGR,
        "bgra8": cv2.COLOR_BGRA2BGR,
        "rgba8": cv2.COLOR_RGBA2BGR,
        "mono8": cv2.COLOR_GRAY2BGR,
    }[encoding]
    src = img[:, :, 0] if channels == 1 else img
    return np.asarray(cv2.cvtColor(np.ascontiguousarray(src), code), dtype=np.uint8)


def image_to_buffer(image: ImageU8) -> tuple[str, int, int, int, bytes]:
    """``(encoding, width, height, step, data)`` of a BGR uint8 image (encoding ``bgr8``).

    Raises:
        ImageError: not an ``h x w x 3`` uint8 array.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3:
        raise ImageError("expected an h x w x 3 uint8 BGR image")
    if image.shape[2] != 3:
        raise ImageError(f"expected 3 channels, got {image.shape[2]}")
    h, w = image.shape[:2]
    return "bgr8", w, h, 3 * w, np.ascontiguousarray(image).tobytes()
