"""What every field codec shares: the coded form, the active rows, the reader contract.

A codec sees the samples ``(nr, nq, H, W, C)`` as ``H*W*C`` *rows* (one pixel
channel each, flat index ``(y*W + x)*C + c``), each an image over the light grid.
Rows whose samples are all exactly zero (background) are not coded at all; a bitmap
says which rows are active.

A reader holds a codec's compressed form in memory (quantised coefficients or
factors, never the samples) and answers the two questions relighting asks:

- ``weighted_sum(weights, out)``: ``out += sum_{j,i} weights[j, i] * samples[j, i]``
  for ``weights`` ``(nr, nq, C)`` that touch a few samples (on-plane lights);
- ``gather(i0, j0, wq, wr)``: per pixel, the bilinear blend of the 2x2 samples of
  the cell ``[j0:j0+2, i0:i0+2]`` (off-plane and directional lights);

and ``decode()`` gives the whole decoded field (for certification and tests).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from rif.store.entropy import pack_array, unpack_array


@dataclass(frozen=True, eq=False)
class Coded:
    """A codec's output: its name, JSON-able parameters and named byte streams."""

    codec: str
    params: dict
    streams: dict[str, bytes] = field(default_factory=dict)

    @property
    def nbytes(self) -> int:
        """Bytes of all streams (the coded payload; the header is extra)."""
        return sum(len(b) for b in self.streams.values())


class Reader(Protocol):
    """The in-memory compressed form of a field's samples (see the module docstring)."""

    def weighted_sum(self, weights: np.ndarray, out: np.ndarray) -> None: ...

    def gather(self, i0: np.ndarray, j0: np.ndarray, wq: np.ndarray, wr: np.ndarray,
               dtype: np.dtype) -> np.ndarray: ...

    def decode(self) -> np.ndarray: ...


def as_rows(samples: np.ndarray) -> np.ndarray:
    """The samples ``(nr, nq, H, W, C)`` as ``(nr, nq, H*W*C)`` (a view)."""
    nr, nq = samples.shape[:2]
    return samples.reshape(nr, nq, -1)


def active_rows(samples: np.ndarray) -> np.ndarray:
    """Flat indices of the rows with some nonzero sample, int64 ascending."""
    rows = as_rows(samples)
    active = np.zeros(rows.shape[-1], bool)
    for j in range(rows.shape[0]):  # one light row at a time: no full-field temporary
        active |= np.any(rows[j] != 0, axis=0)
    return np.flatnonzero(active)


def pack_rows(rows: np.ndarray, count: int) -> bytes:
    """The active rows as a zstd-coded bitmap over ``count`` rows."""
    bitmap = np.zeros(count, bool)
    bitmap[rows] = True
    return pack_array(np.packbits(bitmap))


def unpack_rows(data: bytes, count: int) -> np.ndarray:
    """Undo :func:`pack_rows`: flat active row indices, int64 ascending."""
    bits = unpack_array(data, np.uint8, ((count + 7) // 8,))
    return np.flatnonzero(np.unpackbits(bits)[:count])


def cell_corners(i0: np.ndarray, j0: np.ndarray, wq: np.ndarray, wr: np.ndarray):
    """The four samples of each pixel's cell with their bilinear weights.

    Yields ``(j, i, weight)`` per corner, each flat over pixels.
    """
    i0, j0 = i0.reshape(-1), j0.reshape(-1)
    wq, wr = wq.reshape(-1), wr.reshape(-1)
    for dj, di in ((0, 0), (0, 1), (1, 0), (1, 1)):
        weight = (wr if dj else 1 - wr) * (wq if di else 1 - wq)
        yield j0 + dj, i0 + di, weight
