"""How far the GL path may be from the float64 NumPy reference: the named terms.

One forward error analysis, used by the tests (which hold every GL image to it) and by
the benchmark's extreme cases (which state it); the derivations are in the docstrings
of ``tests/gl/test_gl_relight.py`` (on the plane) and ``tests/offplane_tolerance.py``
(off-plane and directional lights). Every term is a count of float32 unit roundoffs,
a float16 rounding, or a filter-weight quantum; none is a fitted tolerance.

This module is pure NumPy: it imports no GL library.
"""

from __future__ import annotations

import numpy as np

EPS32 = 2.0**-24  # float32 unit roundoff
GRID_ULPS = 9 + 16  # rounding of f = (q - q0) / dq, plus the shader's snap slack
ARITH_ULPS = 8  # mix chain, intensity and storage-scale products
HW_COORD_ULPS = 5  # normalised texel coordinate: sum, reciprocal, product, sampler scale/offset
QUANTISED_WEIGHT = 2.0**-9  # GPUs with 8 fractional filter-weight bits, rounded
HALF_UNIT_ROUNDOFF = 2.0**-11  # float16 has 10 fraction bits
HALF_SUBNORMAL_ROUNDING = 2.0**-25  # half of float16's smallest step 2^-24
# GPUs (llvmpipe too) may flush float32 subnormals (below 2^-126) to zero.
FLUSH_TINY = float(np.finfo(np.float32).tiny)
# Software rasterisers (Mesa llvmpipe, softpipe, swrast; Apple's software renderer):
# they filter textures in float32 without quantising the weights, and there a
# hardware-filtered fetch costs more than the four texelFetch it replaces.
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software rasterizer")


def is_software_renderer(renderer: str) -> bool:
    """Whether a ``GL_RENDERER`` string names a software rasteriser."""
    name = renderer.lower()
    return any(soft in name for soft in SOFTWARE_RENDERERS)


def filter_weight_error(renderer: str, width: int, height: int, lights: int) -> float:
    """The hardware variant's filter-weight error, relative to the sample range.

    A software rasteriser rounds the normalised texel coordinate ``(c + 0.5) / N`` in
    float32 (``HW_COORD_ULPS`` roundings of ``N`` texels on each of the three axes:
    ``W``, ``H`` and the ``lights`` samples); a GPU rounds each of the three weights to
    ``QUANTISED_WEIGHT``.
    """
    if is_software_renderer(renderer):
        return HW_COORD_ULPS * EPS32 * (width + height + lights)
    return 3 * QUANTISED_WEIGHT


__all__ = [
    "ARITH_ULPS", "EPS32", "FLUSH_TINY", "GRID_ULPS", "HALF_SUBNORMAL_ROUNDING",
    "HALF_UNIT_ROUNDOFF", "HW_COORD_ULPS", "QUANTISED_WEIGHT", "SOFTWARE_RENDERERS",
    "filter_weight_error", "is_software_renderer",
]
