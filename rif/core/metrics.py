"""Errors in greylevels of an 8-bit display (docs/design.md §1): ``g = 255 * E / I_max``.

A pixel's error is the largest absolute difference over its channels. Statistics run
over the covered pixels only (a mask), so background never dilutes them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from rif.errors import InputError

DEFAULT_TOLERANCE = 16.0  # greylevels, the paper's suggested n_e (Sec. 6)


def greylevel_error(a: np.ndarray, b: np.ndarray, i_max: float) -> np.ndarray:
    """Per-pixel error map in greylevels, float64 ``(H, W)``, of two ``(H, W, C)`` images."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise InputError(f"images differ in shape: {a.shape} vs {b.shape}")
    if not i_max > 0:
        raise InputError(f"I_max must be > 0, not {i_max}")
    diff = np.abs(a - b) * (255.0 / i_max)
    return diff.max(axis=-1) if diff.ndim == 3 else diff


@dataclass(frozen=True)
class ErrorStats:
    """Greylevel error statistics over the covered pixels."""

    max: float
    p99: float
    mean: float
    over_fraction: float  # fraction of pixels above the tolerance
    tolerance: float
    pixels: int
    worst_pixel: tuple[int, int]  # (row, column)
    histogram: list[int]  # counts per greylevel bin [0,1), [1,2), ... last bin open-ended
    histogram_edges: list[float]

    def as_dict(self) -> dict:
        return asdict(self)


def error_stats(
    error_map: np.ndarray,
    mask: np.ndarray | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    bins: int = 64,
) -> ErrorStats:
    """Statistics of a greylevel error map over ``mask`` (all pixels when None)."""
    err = np.asarray(error_map, np.float64)
    sel = np.ones(err.shape, bool) if mask is None else np.asarray(mask, bool)
    values = err[sel]
    if values.size == 0:
        raise InputError("no covered pixels to measure the error over")
    if not np.all(np.isfinite(values)):
        raise InputError("the error map holds NaN or Inf on covered pixels")
    masked = np.where(sel, err, -np.inf)
    worst = np.unravel_index(int(np.argmax(masked)), err.shape)
    edges = np.arange(bins + 1, dtype=np.float64)
    counts, _ = np.histogram(np.minimum(values, bins - 0.5), bins=edges)
    return ErrorStats(
        max=float(values.max()),
        p99=float(np.percentile(values, 99)),
        mean=float(values.mean()),
        over_fraction=float(np.mean(values > tolerance)),
        tolerance=float(tolerance),
        pixels=int(values.size),
        worst_pixel=(int(worst[0]), int(worst[1])),
        histogram=counts.tolist(),
        histogram_edges=edges.tolist(),
    )


def compare(a, b, i_max: float, mask=None, tolerance: float = DEFAULT_TOLERANCE) -> ErrorStats:
    """Greylevel error statistics of image ``a`` against reference ``b``."""
    return error_stats(greylevel_error(a, b, i_max), mask, tolerance)
