"""A minimal PNG writer: 8-bit greyscale or RGB, no filter, zlib-compressed.

Writing a relit image needs no imaging library: skipping Pillow's import and plugin
scan keeps a one-image ``rif relight`` start-up short. The layout is the PNG
specification's (ISO/IEC 15948, W3C PNG 2nd ed.): the 8-byte signature, an ``IHDR``
chunk (width, height, bit depth 8, colour type 0 grey or 2 RGB, compression 0,
filter 0, interlace 0), one ``IDAT`` chunk holding the zlib stream of the rows (each
prefixed by filter byte 0), and ``IEND``; each chunk is length, type, data, CRC-32.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
COLOUR_TYPES = {1: 0, 3: 2}  # channels -> PNG colour type (grey, RGB)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + \
        struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_png(pixels: np.ndarray, level: int = 6) -> bytes:
    """PNG bytes of uint8 ``(H, W)``, ``(H, W, 1)`` or ``(H, W, 3)`` pixels."""
    a = np.asarray(pixels)
    if a.dtype != np.uint8:
        raise ValueError(f"PNG pixels must be uint8, not {a.dtype}")
    if a.ndim == 2:
        a = a[..., None]
    h, w, c = a.shape
    if c not in COLOUR_TYPES or h < 1 or w < 1:
        raise ValueError(f"PNG pixels must be (H, W[, 1 | 3]), not {pixels.shape}")
    rows = np.concatenate([np.zeros((h, 1), np.uint8), a.reshape(h, w * c)], axis=1)
    header = struct.pack(">IIBBBBB", w, h, 8, COLOUR_TYPES[c], 0, 0, 0)
    return SIGNATURE + _chunk(b"IHDR", header) + \
        _chunk(b"IDAT", zlib.compress(rows.tobytes(), level)) + _chunk(b"IEND", b"")
