"""Off-plane error analysis (paper Sec. 5, 5.1, App. C, E): depth error, depth layers.

With ``c1 = 1`` (unit sample lights, exposure units) and ``eps`` the tolerance in
exposure, a depth error ``|da|`` along the viewing ray keeps the off-plane error within
``eps`` if ``|da| <= K z^3``, ``K = 27 eps / (4 (3 B0 |cos phi| + B1))`` (Eq. (5); the
paper found 3x it tight: ``modified``). Layers: the radiometric depth
``a_hat = sqrt(K |cos phi|) z`` turns Eq. (6) into ``a_{i+1} - a_{i+1}^3 = a_i + a_i^3``,
solved in closed form by Eq. (7). The printed exponent 1/3 and the lost minus sign of
Eq. (6) are read as in docs/design.md ("Readings of the paper"); ``V`` points from the
surface to the camera, hence ``|cos phi|``.

:func:`kappa` is the one Python form of ``a_hat / z``; its GLSL twin, named the same,
is in ``shaders/include/offplane.glsl``. The layer *tables* built from Eq. (7) (for
relighting and for depth recovery) are ``rif.core.layers``'.
"""

from __future__ import annotations

import math
import numpy as np

from rif.errors import InputError

__all__ = [
    "A_INF", "H_MAX", "MAX_EQ7_LAYERS", "DepthLayerError", "OffPlaneError", "depth_error_bound",
    "depth_k", "depth_layers", "depth_layers_bisect", "eps_tilde", "geometric_depth", "kappa",
    "layer_next", "radiometric_depth",
]

A_INF = (np.cbrt(1 + math.sqrt(2)) + np.cbrt(1 - math.sqrt(2))) / math.sqrt(3)  # 0.3441...
H_MAX = 2 / (3 * math.sqrt(3))  # largest a_{i+1/2} for which Eq. (7) has a root
MAX_EQ7_LAYERS = 10000  # depth_layers' default cap (the count grows like 1 / (4 a0^2))


class OffPlaneError(InputError):
    """An input of the off-plane analysis (cos phi, start depth) that cannot be used."""


class DepthLayerError(OffPlaneError):
    """Depth layers that would not end: increments vanish (cos phi << 1) or too many."""


def _cos(cos_phi: float) -> float:
    c = abs(float(cos_phi))
    if not 0 < c <= 1:
        raise OffPlaneError(f"cos phi must be in (0, 1] in magnitude, not {cos_phi!r}")
    return c


def depth_k(eps: float, b0: float, b1: float, cos_phi: float, modified: bool) -> float:
    """``K`` of Eq. (6): ``|da| <= K z^3``, ``K = (3 if modified) 27 eps / (4 (3 B0 c + B1))``."""
    c = _cos(cos_phi)
    return (3.0 if modified else 1.0) * 27 * eps / (4 * (3 * b0 * c + b1))


def eps_tilde(eps: float, modified: bool = False) -> float:
    """``eps~ = 27 eps / 4`` (three times it for the paper's "modified" bound): the
    numerator of :func:`kappa`, so that ``kappa^2 = K |cos phi|``."""
    return (3.0 if modified else 1.0) * 27.0 * eps / 4.0


def kappa(cos_phi: float | np.ndarray, eps_t: float, b0: float, b1: float) -> np.ndarray:
    """``a_hat / z = sqrt(eps~ |cos phi| / (3 B0 |cos phi| + B1))``: radiometric depth per
    unit distance to the qr plane, for rays with ``cos phi`` (float64, elementwise);
    ``eps_t`` is :func:`eps_tilde`. The GLSL twin is ``offplane.glsl``'s ``kappa``."""
    c = np.abs(np.asarray(cos_phi, np.float64))
    return np.sqrt(eps_t * c / (3.0 * b0 * c + b1))


def depth_error_bound(z: float | np.ndarray, eps: float, b0: float, b1: float,
                      cos_phi: float = 1.0, modified: bool = False) -> float | np.ndarray:
    """Eq. (5): ``|da| <= 27 z^3 eps / (4 (3 B0 |cos phi| + B1))`` (``c1 = 1``); the paper's
    empirical "modified" bound is three times it (Sec. 6)."""
    return depth_k(eps, b0, b1, cos_phi, modified) * np.asarray(z, np.float64) ** 3


def radiometric_depth(z: float | np.ndarray, eps: float, b0: float, b1: float,
                      cos_phi: float = 1.0, modified: bool = False) -> float | np.ndarray:
    """``a_hat = (eps~ |cos phi| / (3 B0 |cos phi| + B1))^(1/2) z`` (exponent 1/2: the
    one that turns Eq. (6) into ``a_{i+1} - a_{i+1}^3 = a_i + a_i^3``; docs/design.md,
    "Readings of the paper")."""
    k = kappa(_cos(cos_phi), eps_tilde(eps, modified), b0, b1)
    return float(k) * np.asarray(z, np.float64)


def geometric_depth(a_hat: float | np.ndarray, eps: float, b0: float, b1: float,
                    cos_phi: float = 1.0, modified: bool = False, z0: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(z, a)``: depth from the qr plane, and along the viewing ray ``a = (z - z0)/|cos phi|``
    (``z = a |cos phi| + z0``, ``z0`` the camera's depth), of radiometric depth ``a_hat``."""
    c = _cos(cos_phi)
    z = np.asarray(a_hat, np.float64) / float(kappa(c, eps_tilde(eps, modified), b0, b1))
    return z, (z - z0) / c


def layer_next(a_half: float | np.ndarray) -> np.ndarray:
    """Eq. (7): the root of ``x - x^3 = a_half`` in ``[0, 1/sqrt 3]``,
    ``2/sqrt3 cos(arccos(-3 sqrt3/2 a_half)/3 + 4 pi/3)``; ``inf`` where ``a_half > 2/(3 sqrt3)``
    (no root: the last layer reaches infinity). The arccos argument is clipped to [-1, 1]."""
    h = np.asarray(a_half, np.float64)
    arg = np.clip(-1.5 * math.sqrt(3) * h, -1.0, 1.0)
    x = 2 / math.sqrt(3) * np.cos(np.arccos(arg) / 3 + 4 * math.pi / 3)
    return np.where(h > H_MAX * (1 + 1e-15), np.inf, np.maximum(x, 0.0))


def depth_layers(a0: float, max_layers: int = MAX_EQ7_LAYERS) -> tuple[np.ndarray, np.ndarray]:
    """Layers from radiometric depth ``a0`` by Eq. (7) until one reaches infinity:
    ``(start, rep)`` float64 ``(K,)``; layer ``i`` is ``[start[i], start[i+1])`` (the last
    one to infinity), represented by ``rep[i] = start[i] + start[i]^3``.

    Past ``A_INF`` (0.3441...) the next layer is the last. The count grows like
    ``1/(4 a0^2)``: a vanishing ``a0`` (``cos phi << 1``, Sec. 5.1) raises DepthLayerError
    beyond ``max_layers`` instead of looping for ever.
    """
    a = float(a0)
    if not (math.isfinite(a) and a > 0):
        raise DepthLayerError(f"depth layers need a radiometric start depth > 0, not {a0!r}; "
                              "a zero start (cos phi = 0 or z = 0) has no layers")
    start, rep = [], []
    while True:
        if len(start) >= max_layers:
            est = 1 / (4 * a0 * a0)
            raise DepthLayerError(
                f"depth layers from radiometric depth {a0:.3g} need about {est:.3g} layers, "
                f"over max_layers = {max_layers} (increments 2a^3 vanish as cos phi -> 0): "
                f"raise max_layers or start from approximate geometry (Sec. 5.1)")
        h = a + a**3
        start.append(a)
        rep.append(h)
        nxt = float(layer_next(h))
        if not math.isfinite(nxt):
            return np.array(start), np.array(rep)
        if nxt <= a:  # cannot happen for a > 0 in exact arithmetic; guard the loop
            raise DepthLayerError(f"depth layers stopped growing at radiometric depth {a:.17g}")
        a = nxt


def depth_layers_bisect(a0: float, k: float, cos_phi: float, z0: float, n: int) -> np.ndarray:
    """The first ``n + 1`` layer starts in ray depth ``a`` by solving Eq. (6) directly by
    bisection: ``a' - K (a' c + z0)^3 = a + K (a c + z0)^3`` (``c = |cos phi|``; the sign lost
    in extraction restored), on the increasing branch ``3 K c z^2 <= 1``."""
    c = abs(cos_phi)
    out = [float(a0)]
    for _ in range(n):
        a = out[-1]
        rhs = a + k * (a * c + z0) ** 3
        lo, hi = a, (1 / math.sqrt(3 * k * c) - z0) / c  # f(a) = a - K z^3 peaks at hi
        if hi - k * (hi * c + z0) ** 3 < rhs:
            break
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid - k * (mid * c + z0) ** 3 < rhs:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 4e-16 * hi:
                break
        out.append(0.5 * (lo + hi))
    return np.array(out)
