"""A pack file: one JSON header and named byte blobs in one file.

Layout: the 8 bytes ``MAGIC``, the header's length as a little-endian uint64, the
header (UTF-8 JSON object), then the blobs back to back. The header's ``"blobs"``
entry maps each blob's name to ``[offset, length]`` (offset from the end of the
header). Any JSON reader and a seek read it; a blob is fetched without reading the
others. Writes are atomic.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

from rif.errors import InputError
from rif.io.atomic import atomic_path

MAGIC = b"RIFPACK\n"
_LENGTH = struct.Struct("<Q")
MAX_HEADER = 1 << 30  # a header larger than this is corruption, not a field


class PackFileError(InputError):
    """A pack file that cannot be read; the message names the problem."""


def is_pack_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a readable file that starts with the pack magic."""
    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


def write_pack(path: str | os.PathLike, header: dict, blobs: dict[str, bytes]) -> None:
    """Write ``header`` (JSON-able, without a ``"blobs"`` key) and ``blobs`` atomically."""
    if "blobs" in header:
        raise ValueError("the pack header's 'blobs' key is the writer's")
    table, offset = {}, 0
    for name, data in blobs.items():
        table[name] = [offset, len(data)]
        offset += len(data)
    text = json.dumps(dict(header, blobs=table), sort_keys=True, allow_nan=False).encode()
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(MAGIC)
        f.write(_LENGTH.pack(len(text)))
        f.write(text)
        for data in blobs.values():
            f.write(data)


def read_pack(path: str | os.PathLike) -> tuple[dict, dict[str, bytes]]:
    """The header and every blob of a pack file; problems are one-line PackFileErrors."""
    path = Path(path)
    if not path.is_file():
        raise PackFileError(f"{path}: no such file")
    data = path.read_bytes()
    if data[:len(MAGIC)] != MAGIC:
        raise PackFileError(f"{path}: not a rif pack file (it does not start with {MAGIC!r})")
    start = len(MAGIC) + _LENGTH.size
    if len(data) < start:
        raise PackFileError(f"{path}: truncated before the header length")
    (length,) = _LENGTH.unpack_from(data, len(MAGIC))
    if length > MAX_HEADER or start + length > len(data):
        raise PackFileError(f"{path}: truncated or corrupt header ({length} bytes announced)")
    try:
        header = json.loads(data[start:start + length])
        table = header.pop("blobs")
    except (ValueError, KeyError, AttributeError, TypeError):
        raise PackFileError(f"{path}: the header is not a JSON object with a 'blobs' table") from None
    base = start + length
    blobs = {}
    for name, entry in table.items():
        ok = isinstance(entry, list) and len(entry) == 2 and all(isinstance(v, int) and v >= 0 for v in entry)
        if not ok or base + entry[0] + entry[1] > len(data):
            raise PackFileError(f"{path}: blob {name!r} is truncated or its table entry {entry!r} is bad")
        blobs[name] = data[base + entry[0]:base + entry[0] + entry[1]]
    return header, blobs
