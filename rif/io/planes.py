"""8-bit coefficient planes: the affine byte code every RTI format stores.

Each format stores a per-plane affine code ``value = raw * step + offset`` with ``raw`` a
byte in [0, 255]; only the way ``step`` and ``offset`` are written differs:

``ptm``      PTM 1.2: ``value = (raw - bias) * scale``, ``bias`` an *integer* in [0, 255]
             (so ``step = scale``, ``offset = -bias * scale``).
``rti``      HSH ``.rti`` of RTIBuilder/RTIViewer: ``value = raw / 255 * scale + bias``,
             float32 ``scale`` and ``bias`` (``step = scale / 255``, ``offset = bias``).
``relight``  relight/OpenLIME ``info.json``: ``value = (raw / 255 - bias) * scale * 255``
             (``step = scale``, ``offset = -255 * bias * scale``).

``encode_planes`` picks the code that spans each plane's range and rounds to the nearest
byte: the error it adds to a plane is at most ``step / 2`` (the *declared* quantisation
error, ``QuantisedPlanes.half_step``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RULES = ("ptm", "rti", "relight")


@dataclass(frozen=True, eq=False)
class QuantisedPlanes:
    """Bytes ``raw`` uint8 ``(..., P)`` and the per-plane code ``step``, ``offset`` (P,)."""

    raw: np.ndarray
    step: np.ndarray
    offset: np.ndarray

    def decode(self, raw: np.ndarray | None = None) -> np.ndarray:
        """float64 values of ``raw`` (default the stored bytes) under this code."""
        raw = self.raw if raw is None else raw
        return raw.astype(np.float64) * self.step + self.offset

    @property
    def half_step(self) -> np.ndarray:
        """The most rounding moves each plane's value, float64 ``(P,)``."""
        return 0.5 * self.step


def _span(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where(hi > lo, hi - lo, np.maximum(np.abs(hi), 1.0) * 1e-6)


def encode_planes(values: np.ndarray, rule: str) -> QuantisedPlanes:
    """Quantise float ``values`` ``(..., P)`` plane by plane under a format's ``rule``."""
    if rule not in RULES:
        raise ValueError(f"quantisation rule must be one of {RULES}, not {rule!r}")
    v = np.asarray(values, np.float64)
    flat = v.reshape(-1, v.shape[-1])
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    if rule == "ptm":
        # Integer bias: the byte of value 0. Pick it in proportion, then the scale that
        # keeps both ends of the range inside [0, 255].
        lo0, hi0 = np.minimum(lo, 0.0), np.maximum(hi, 0.0)
        bias = np.clip(np.rint(255.0 * -lo0 / _span(lo0, hi0)), 0, 255)
        up = np.where(bias < 255, hi0 / np.maximum(255.0 - bias, 1.0), 0.0)
        down = np.where(bias > 0, -lo0 / np.maximum(bias, 1.0), 0.0)
        step = np.maximum(np.maximum(up, down), _span(lo0, hi0) / 255.0 * 1e-3)
        offset = -bias * step
    else:
        step = _span(lo, hi) / 255.0
        offset = lo
        if rule == "rti":  # written as float32: the code the reader sees is the rounded one
            step = (step * 255.0).astype(np.float32).astype(np.float64) / 255.0
            offset = offset.astype(np.float32).astype(np.float64)
    raw = np.clip(np.rint((v - offset) / step), 0, 255).astype(np.uint8)
    return QuantisedPlanes(raw, step, offset)


def ptm_header_code(q: QuantisedPlanes) -> tuple[list[float], list[int]]:
    """``(scale, bias)`` as a PTM 1.2 header writes them."""
    return [float(s) for s in q.step], [round(-o / s) for o, s in zip(q.offset, q.step, strict=True)]


def rti_header_code(q: QuantisedPlanes) -> tuple[np.ndarray, np.ndarray]:
    """``(scale, bias)`` float32 as an HSH ``.rti`` header writes them."""
    return (q.step * 255.0).astype(np.float32), q.offset.astype(np.float32)


def relight_json_code(q: QuantisedPlanes) -> tuple[list[float], list[float]]:
    """``(scale, bias)`` as relight's ``info.json`` writes them."""
    return [float(s) for s in q.step], [float(-o / (255.0 * s)) for o, s in
                                        zip(q.offset, q.step, strict=True)]
