"""A compressed field: a field's description with its samples in coded form.

:class:`CompressedField` carries everything a :class:`rif.core.field.Field` has (grid,
camera, ``I_max``, depth, mask, meta, light kind) except the sample array; the
samples live in a codec's payload with the certificate of their added error. It
relights without decompressing the field: :meth:`CompressedField.relighter` is the
NumPy relighter reading the codec's in-memory form (each light decodes only its
cell's samples), and the result equals relighting :meth:`CompressedField.decoded`
to float32 rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from rif.core.field import CHANNELS_BY_COUNT, Camera, Field, LightGrid
from rif.core.relight import NumpyRelighter
from rif.store.certify import Certificate, compress_samples, reader_for
from rif.store.codec import Coded, Reader

HALF_BYTES = 2  # the raw-storage reference: every sample as one half float


@dataclass(frozen=True, eq=False)
class CompressedField:
    """A field whose samples are coded (see the module docstring).

    ``coded.params["shape"]`` is the samples' shape ``(nr, nq, H, W, C)``; ``depth``
    float32 ``(H, W)`` or None; ``mask`` bool ``(H, W)`` or None.
    """

    coded: Coded
    certificate: Certificate
    grid: LightGrid
    camera: Camera
    i_max: float
    depth: np.ndarray | None = None
    mask: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    light_kind: str = "point"

    @classmethod
    def from_field(cls, source: Field, codec: str, max_added_error: float, *,
                   progress: bool = False, **options) -> CompressedField:
        """Compress ``source`` within ``max_added_error`` greylevels on every sample."""
        coded, certificate = compress_samples(source, codec, max_added_error, progress=progress, **options)
        return cls(coded, certificate, source.grid, source.camera, source.i_max, source.depth,
                   source.mask, dict(source.meta), source.light_kind)

    @property
    def samples_shape(self) -> tuple[int, int, int, int, int]:
        return tuple(self.coded.params["shape"])

    @property
    def shape(self) -> tuple[int, int, int]:
        """Image shape ``(H, W, C)``."""
        return self.samples_shape[2:]

    @property
    def channels(self) -> tuple[str, ...]:
        return CHANNELS_BY_COUNT[self.shape[-1]]

    @property
    def raw_half_bytes(self) -> int:
        """Bytes of the samples stored raw as half floats."""
        return int(np.prod(self.samples_shape)) * HALF_BYTES

    @property
    def ratio_to_half(self) -> float:
        """Raw half storage over the coded payload's bytes."""
        return self.raw_half_bytes / max(1, self.coded.nbytes)

    @cached_property
    def reader(self) -> Reader:
        """The codec's in-memory form (built once, on first use)."""
        return reader_for(self.coded)

    def decoded(self) -> Field:
        """The decoded field (all samples in memory)."""
        return Field(self.reader.decode(), self.grid, self.camera, self.i_max, depth=self.depth,
                     mask=self.mask, meta=dict(self.meta), light_kind=self.light_kind)

    def relighter(self, *, dtype: type = np.float32) -> NumpyRelighter:
        """The NumPy relighter reading the compressed form (``relight(lights, ...)``)."""
        return NumpyRelighter(self, dtype=dtype, reader=self.reader)
