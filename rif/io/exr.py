"""OpenEXR files checked before the library touches them, and the library kept quiet.

:func:`scan` reads a single-part scanline file's structure itself: the header's
attributes, the channel list and data window, the chunk offset table, and (with
``verify``) every chunk's leader and its decompressed size. A problem names the
first bad chunk ("chunk 3 of 8 (scanlines 48..63) at byte 1234: ..."), and the file's
declared sizes are known before anything is allocated.

:func:`quiet` wraps every call into the OpenEXR library: the C library writes its
own error lines to file descriptor 2 (and the Python binding warnings to 1); they are
captured at the descriptor level and dropped, so the user sees only rif's one line.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import struct
import sys
import tempfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rif.errors import InputError

MAGIC = b"\x76\x2f\x31\x01"
_TILED, _LONG_NAMES, _DEEP, _MULTIPART = 0x200, 0x400, 0x800, 0x1000
# Scanlines per chunk by compression code (OpenEXR file layout): NONE, RLE, ZIPS, ZIP,
# PIZ, PXR24, B44, B44A, DWAA, DWAB, HTJ2K.
LINES_PER_CHUNK = {0: 1, 1: 1, 2: 1, 3: 16, 4: 32, 5: 16, 6: 32, 7: 32, 8: 32, 9: 256, 10: 32}
PIXEL_BYTES = {0: 4, 1: 2, 2: 4}  # UINT, HALF, FLOAT
_ZLIB = (2, 3)  # ZIPS, ZIP: chunks are zlib streams, checked by decompressing them


class ExrError(InputError):
    """An EXR file whose structure is broken; the message names where."""


@dataclass(frozen=True)
class Layout:
    """What a scanline EXR file declares, read from its bytes.

    ``channels`` maps name -> pixel type (0 UINT, 1 HALF, 2 FLOAT); ``window`` is the
    data window ``(x0, y0, x1, y1)``; ``offsets`` the chunk offset table.
    """

    size: int
    channels: dict
    window: tuple[int, int, int, int]
    compression: int
    table_end: int
    offsets: tuple[int, ...]

    @property
    def width(self) -> int:
        return self.window[2] - self.window[0] + 1

    @property
    def height(self) -> int:
        return self.window[3] - self.window[1] + 1

    @property
    def lines_per_chunk(self) -> int:
        return LINES_PER_CHUNK[self.compression]

    @property
    def line_bytes(self) -> int:
        """Uncompressed bytes of one scanline of every channel."""
        return self.width * sum(PIXEL_BYTES[t] for t in self.channels.values())

    def chunk_lines(self, k: int) -> tuple[int, int]:
        """First and last scanline of chunk ``k``."""
        y0 = self.window[1] + k * self.lines_per_chunk
        return y0, min(y0 + self.lines_per_chunk - 1, self.window[3])


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Capture file descriptors 1 and 2 (the OpenEXR library's own messages) and drop them."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    saved = []
    with tempfile.TemporaryFile() as sink:
        try:
            for fd in (1, 2):
                saved.append((fd, os.dup(fd)))
                os.dup2(sink.fileno(), fd)
            yield
        finally:
            with contextlib.suppress(Exception):
                ctypes.CDLL(None).fflush(None)  # C stdio (and synced C++ streams) buffers
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)


def _cstring(data: bytes, at: int, limit: int, path: Path, what: str) -> tuple[str, int]:
    end = data.find(b"\0", at, at + limit + 1)
    if end < 0:
        raise ExrError(f"{path}: header {what} at byte {at} is not terminated (truncated or corrupt header)")
    try:
        return data[at:end].decode("ascii"), end + 1
    except UnicodeDecodeError:
        raise ExrError(f"{path}: header {what} at byte {at} is not ASCII (corrupt header)") from None


def _chlist(value: bytes, path: Path) -> dict:
    channels, at = {}, 0
    while at < len(value) and value[at] != 0:
        name, at = _cstring(value, at, 255, path, "channel name")
        if at + 16 > len(value):
            raise ExrError(f"{path}: channel list is truncated at channel {name!r}")
        ptype, _, xs, ys = struct.unpack_from("<iB3xii", value, at)
        at += 16
        if ptype not in PIXEL_BYTES or (xs, ys) != (1, 1):
            raise ExrError(f"{path}: channel {name!r} has pixel type {ptype} and sampling "
                           f"{xs}x{ys}; rif reads UINT/HALF/FLOAT channels sampled 1x1")
        channels[name] = ptype
    return channels


def _attributes(data: bytes, at: int, path: Path, long_names: bool) -> tuple[dict, int]:
    limit = 255 if long_names else 31
    attrs: dict = {}
    while True:
        if at >= len(data):
            raise ExrError(f"{path}: the header is truncated at byte {at}")
        if data[at] == 0:
            return attrs, at + 1
        name, at = _cstring(data, at, limit, path, "attribute name")
        kind, at = _cstring(data, at, limit, path, f"type of attribute {name!r}")
        if at + 4 > len(data):
            raise ExrError(f"{path}: the header is truncated in attribute {name!r}")
        (size,) = struct.unpack_from("<i", data, at)
        at += 4
        if size < 0 or at + size > len(data):
            raise ExrError(f"{path}: header attribute {name!r} declares {size} bytes, beyond the "
                           f"file's {len(data)} (truncated or corrupt header)")
        attrs[name] = (kind, data[at:at + size])
        at += size


def _header(path: Path, data: bytes) -> tuple[dict, int]:
    if len(data) < 8 or data[:4] != MAGIC:
        raise ExrError(f"{path}: not an OpenEXR file (no EXR magic number)")
    (flags,) = struct.unpack_from("<I", data, 4)
    if flags & 0xFF != 2 or flags & (_TILED | _DEEP | _MULTIPART):
        raise ExrError(f"{path}: EXR version/flags {flags:#x}: rif reads single-part scanline "
                       "EXR version 2 files")
    return _attributes(data, 8, path, bool(flags & _LONG_NAMES))


def _required(attrs: dict, name: str, kind: str, size: int, path: Path) -> bytes:
    if name not in attrs or attrs[name][0] != kind or len(attrs[name][1]) != size:
        got = attrs[name][0] if name in attrs else "missing"
        raise ExrError(f"{path}: EXR attribute {name!r} must be a {kind} ({got})")
    return attrs[name][1]


def scan(path: str | os.PathLike, verify: bool = False) -> Layout:
    """The structure of a single-part scanline EXR file, checked against its byte size.

    Always (cheap: 8 bytes a chunk): every offset of the table and every chunk's leader
    (scanline, byte count) must fit the file. With ``verify`` zlib chunks are also
    decompressed and must give exactly their scanlines' bytes.

    Raises
    ------
    ExrError
        Naming the first bad chunk, or the header problem.
    """
    path = Path(path)
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(0)
        head = f.read(min(size, 64 * 2**20))
        attrs, at = _header(path, head)
        (compression,) = _required(attrs, "compression", "compression", 1, path)
        window = struct.unpack("<4i", _required(attrs, "dataWindow", "box2i", 16, path))
        if "channels" not in attrs or attrs["channels"][0] != "chlist":
            raise ExrError(f"{path}: EXR attribute 'channels' is missing")
        channels = _chlist(attrs["channels"][1], path)
        if compression not in LINES_PER_CHUNK:
            raise ExrError(f"{path}: unknown EXR compression code {compression}")
        if window[2] < window[0] or window[3] < window[1]:
            raise ExrError(f"{path}: the EXR data window {window} is empty")
        lines = window[3] - window[1] + 1
        count = -(-lines // LINES_PER_CHUNK[compression])
        if at + 8 * count > size:
            raise ExrError(f"{path}: truncated: the chunk offset table ({count} chunks) ends at "
                           f"byte {at + 8 * count}, past the end of the file ({size} bytes)")
        f.seek(at)
        offsets = struct.unpack(f"<{count}Q", f.read(8 * count))
        layout = Layout(size, channels, window, compression, at + 8 * count, offsets)
        for k in range(count):
            _check_chunk(f, path, layout, k, verify)
    return layout


def _chunk_message(path: Path, layout: Layout, k: int, what: str) -> str:
    y0, y1 = layout.chunk_lines(k)
    return (f"{path}: chunk {k} of {len(layout.offsets)} (scanlines {y0}..{y1}) at byte "
            f"{layout.offsets[k]} {what}")


_PAST_END = "ends past the end of the file ({} bytes): truncated"


def _check_chunk(f, path: Path, layout: Layout, k: int, verify: bool) -> None:
    """Chunk ``k``'s offset and leader (scanline, size) against the file; with ``verify``
    also its data (zlib chunks must decompress to exactly their scanlines' bytes)."""
    off = layout.offsets[k]
    if not layout.table_end <= off <= layout.size - 8:
        raise ExrError(_chunk_message(path, layout, k, _PAST_END.format(layout.size) if off > layout.size - 8
                                      else "points into the header: corrupt"))
    f.seek(off)
    y, packed = struct.unpack("<ii", f.read(8))
    y0, y1 = layout.chunk_lines(k)
    raw = (y1 - y0 + 1) * layout.line_bytes
    if y != y0:
        raise ExrError(_chunk_message(path, layout, k, f"starts at scanline {y}, not {y0}: corrupt"))
    if not 0 < packed <= raw or layout.offsets[k] + 8 + packed > layout.size:
        what = (_PAST_END.format(layout.size) if 0 < packed <= raw
                else f"declares {packed} bytes (at most {raw}): corrupt")
        raise ExrError(_chunk_message(path, layout, k, what))
    if verify and layout.compression in _ZLIB and packed < raw:
        inflate = zlib.decompressobj()
        try:
            out = inflate.decompress(f.read(packed), raw + 1)  # never more than one chunk's bytes
        except zlib.error:
            out = b""
        if len(out) != raw or not inflate.eof:  # eof: the stream ended and its checksum matched
            raise ExrError(_chunk_message(path, layout, k, "does not decompress: corrupt data"))


__all__ = ["ExrError", "Layout", "quiet", "scan"]
