"""Image decoding: format by content, size before decode, truncation and corruption refused."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest

from app.core.vision.errors import InputError
from app.core.vision.imageio import decode_image, image_dimensions, sniff_format


def _jpeg(w: int = 64, h: int = 48) -> bytes:
    ok, buf = cv2.imencode(".jpg", np.full((h, w, 3), 128, np.uint8))
    assert ok
    return buf.tobytes()


def _png_header_only(w: int, h: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    return b"\x89PNG\r\n\x1a\n" + chunk


def test_dimensions_from_headers() -> None:
    assert image_dimensions(_jpeg(64, 48)) == (64, 48)
    _ok, png = cv2.imencode(".png", np.zeros((30, 20, 3), np.uint8))
    assert image_dimensions(png.tobytes()) == (20, 30)
    assert sniff_format(b"GIF89a....") is None


def test_decode_round_trip() -> None:
    img = decode_image(_jpeg(), "x")
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8


def test_decompression_bomb_refused_before_decoding() -> None:
    bomb = _png_header_only(100_000, 100_000)
    with pytest.raises(InputError, match="above the limit"):
        decode_image(bomb, "bomb.png")


@pytest.mark.parametrize(("data", "message"), [
    (b"", "is empty"),
    (b"hello world", "not a JPEG or PNG"),
    (_jpeg()[:-40], "truncated JPEG"),
    (b"\xff\xd8\xff\xe0\x00\x04ab\xff\xd9", "no frame header"),
    (b"\xff\xd8\xff\xe0\x00\x10JFIF" + b"\x00" * 20, "header is damaged"),
])
def test_bad_bytes(data: bytes, message: str) -> None:
    with pytest.raises(InputError, match=message):
        decode_image(data, "upload")
