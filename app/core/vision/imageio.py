"""Decoding image bytes safely: format by content, size read from the header before decoding, clear errors.

Only JPEG and PNG are accepted. The pixel count is read from the file header first, so that a
decompression bomb (a small file that claims a huge image) is refused before any memory is spent on it.
"""

from __future__ import annotations

import struct

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.errors import InputError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")  # the file names of the formats accepted (folders of frames)
MAX_PIXELS_DEFAULT = 40_000_000  # a 3840x1080 frame is 4.1 Mpx; this leaves room for any real camera

_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def sniff_format(data: bytes) -> str | None:
    """'jpeg', 'png' or None, from the magic bytes."""
    if data[:3] == b"\xff\xd8\xff":
        return "jpeg"
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "png"
    return None


def image_dimensions(data: bytes) -> tuple[int, int]:
    """(width, height) from a JPEG or PNG header, without decoding. Raises InputError if unreadable."""
    fmt = sniff_format(data)
    if fmt == "png":
        if len(data) < 24 or data[12:16] != b"IHDR":
            raise InputError("PNG header is damaged (no IHDR chunk)")
        w, h = struct.unpack(">II", data[16:24])
        return int(w), int(h)
    if fmt == "jpeg":
        i = 2
        while i + 4 <= len(data):
            if data[i] != 0xFF:
                raise InputError("JPEG header is damaged (marker expected)")
            marker = data[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            if marker == 0xD9:  # end of image before any frame header
                break
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                i += 2
                continue
            (length,) = struct.unpack(">H", data[i + 2:i + 4])
            if marker in _JPEG_SOF:
                if i + 9 > len(data):
                    break
                h, w = struct.unpack(">HH", data[i + 5:i + 9])
                return int(w), int(h)
            i += 2 + length
        raise InputError("JPEG has no frame header (SOF marker): the file is truncated or damaged")
    raise InputError("not a JPEG or PNG image (checked by content, not by file name)")


def decode_image(data: bytes, name: str = "image", max_pixels: int = MAX_PIXELS_DEFAULT) -> NDArray[np.uint8]:
    """Decode JPEG/PNG bytes to a BGR uint8 array, refusing oversized, truncated or corrupt files."""
    if not data:
        raise InputError(f"{name} is empty")
    fmt = sniff_format(data)
    if fmt is None:
        raise InputError(f"{name} is not a JPEG or PNG image (checked by content, not by file name)")
    w, h = image_dimensions(data)
    if w <= 0 or h <= 0:
        raise InputError(f"{name} declares an empty {w}x{h} image")
    if w * h > max_pixels:
        raise InputError(f"{name} declares {w}x{h} = {w * h} pixels, above the limit of {max_pixels}")
    if fmt == "jpeg" and data.rstrip(b"\x00")[-2:] != b"\xff\xd9":
        raise InputError(f"{name} is a truncated JPEG (no end-of-image marker)")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{name} could not be decoded: the {fmt.upper()} data is corrupt")
    return img


def read_image(path: str, max_pixels: int = MAX_PIXELS_DEFAULT) -> NDArray[np.uint8]:
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise InputError(f"cannot read image {path}: {exc.strerror or exc}") from exc
    return decode_image(data, name=path, max_pixels=max_pixels)
