"""Entropy coding of quantised integers and raw arrays through zstandard.

Quantised transform coefficients are mostly small: they are stored as one ``int8``
stream (values in ``[-127, 127]``) plus an ``int32`` escape stream for the few
larger ones (their ``int8`` slot holds ``-128``), each compressed by zstd. Measured
on the glossy-blob DCT coefficients this is 15% smaller than one ``int16`` stream
(level 22 gains under 1% over 19; the field is written once and read many times).
"""

from __future__ import annotations

import numpy as np
import zstandard

ESCAPE = -128  # the int8 slot of a value held in the escape stream
LEVEL = 22  # zstd level


def compress_bytes(data: bytes, level: int = LEVEL) -> bytes:
    """zstd-compress ``data``."""
    return zstandard.ZstdCompressor(level=level).compress(data)


def decompress_bytes(data: bytes) -> bytes:
    """Undo :func:`compress_bytes`."""
    return zstandard.ZstdDecompressor().decompress(data)


def pack_ints(values: np.ndarray, level: int = LEVEL) -> dict[str, bytes]:
    """Code an integer array (any shape, read back flat) as two zstd streams.

    Returns ``{"small": ..., "escape": ...}``; see :func:`unpack_ints`.
    """
    flat = np.asarray(values, np.int64).reshape(-1)
    big = (flat > 127) | (flat < -127)
    small = np.where(big, ESCAPE, flat).astype(np.int8)
    escape = flat[big].astype(np.int32)
    if np.any(flat[big] != escape):
        raise OverflowError("a quantised value does not fit int32")
    return {"small": compress_bytes(small.tobytes(), level),
            "escape": compress_bytes(escape.tobytes(), level)}


def unpack_ints(streams: dict[str, bytes]) -> np.ndarray:
    """The flat ``int32`` array :func:`pack_ints` coded."""
    small = np.frombuffer(decompress_bytes(streams["small"]), np.int8).astype(np.int32)
    escape = np.frombuffer(decompress_bytes(streams["escape"]), np.int32)
    slots = small == ESCAPE
    if np.count_nonzero(slots) != escape.size:
        raise ValueError(f"corrupt integer streams: {np.count_nonzero(slots)} escape slots "
                         f"but {escape.size} escaped values")
    small[slots] = escape
    return small


def pack_array(values: np.ndarray, level: int = LEVEL) -> bytes:
    """zstd of an array's raw little-endian bytes (dtype and shape are kept by the caller)."""
    return compress_bytes(np.ascontiguousarray(values).tobytes(), level)


def unpack_array(data: bytes, dtype, shape: tuple[int, ...]) -> np.ndarray:
    """Undo :func:`pack_array`; the bytes must hold exactly ``shape`` of ``dtype``."""
    raw = decompress_bytes(data)
    expected = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if len(raw) != expected:
        raise ValueError(f"corrupt array stream: {len(raw)} bytes, expected {expected} for {shape}")
    return np.frombuffer(raw, dtype).reshape(shape).copy()
