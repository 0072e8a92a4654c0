"""NumPy reference relighting (DESIGN §4): the judge the GL path is held to.

On-plane lights: per pixel, bilinear interpolation of the four samples around
``(q, r)`` times the light's intensity; any number of lights superpose. Outside the
grid a declared policy applies: ``clamp`` (to the edge sample) or ``zero`` (the
light contributes nothing and the coverage mask says so).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .field import Field, LightGrid
from .lights import Light, LightError, PointLight, intensity_for_channels

POLICIES = ("clamp", "zero")


@dataclass(frozen=True, eq=False)
class Relit:
    """A relit image: ``image`` ``(H, W, C)`` in the requested dtype; ``coverage`` bool
    ``(H, W)``, False where some light's query fell outside the grid (``zero`` policy)
    or where the field's mask says nothing is seen."""

    image: np.ndarray
    coverage: np.ndarray


def bilinear_weights(grid: LightGrid, q: float, r: float, policy: str = "clamp"):
    """The four samples around ``(q, r)`` and their weights.

    Returns ``(i0, j0, wq, wr, inside)``: samples ``[j0:j0+2, i0:i0+2]`` with weights
    ``(1-wq, wq)`` along q and ``(1-wr, wr)`` along r. ``inside`` is False when the
    point lies outside the grid; under ``clamp`` the weights then select the edge.
    Exactly on a sample the weights are exactly 0 and 1 (bit-exact reproduction).
    """
    if policy not in POLICIES:
        raise ValueError(f"out-of-grid policy must be one of {POLICIES}, not {policy!r}")
    fi, fj = (float(x) for x in grid.index(q, r))
    inside = 0.0 <= fi <= grid.nq - 1 and 0.0 <= fj <= grid.nr - 1
    fi = min(max(fi, 0.0), grid.nq - 1.0)
    fj = min(max(fj, 0.0), grid.nr - 1.0)
    i0 = min(int(np.floor(fi)), grid.nq - 2)
    j0 = min(int(np.floor(fj)), grid.nr - 2)
    return i0, j0, fi - i0, fj - j0, inside


def sample_weights(field: Field, lights: Sequence[Light], policy: str = "clamp"):
    """Superposed interpolation weights of on-plane lights, per sample and channel.

    Returns ``(weights, all_inside)``: float64 ``(nr, nq, C)`` so that the relit image
    is ``sum_{j,i} weights[j, i] * samples[j, i]``, and whether every light was inside.
    """
    nr, nq, _, _, c = field.samples.shape
    weights = np.zeros((nr, nq, c))
    all_inside = True
    for light in lights:
        if not isinstance(light, PointLight) or not light.on_plane:
            raise LightError(
                f"{light!r} is not on the qr plane; off-plane and directional lights need depth"
            )
        power = intensity_for_channels(light, c)
        i0, j0, wq, wr, inside = bilinear_weights(field.grid, *light.position[:2], policy)
        all_inside &= inside
        if not inside and policy == "zero":
            continue
        weights[j0, i0] += (1 - wq) * (1 - wr) * power
        weights[j0, i0 + 1] += wq * (1 - wr) * power
        weights[j0 + 1, i0] += (1 - wq) * wr * power
        weights[j0 + 1, i0 + 1] += wq * wr * power
    return weights, all_inside


def relight(
    field: Field,
    lights: Sequence[Light],
    *,
    policy: str = "clamp",
    dtype: type = np.float32,
) -> Relit:
    """Relight ``field`` under ``lights`` (on the qr plane) by bilinear interpolation.

    Parameters
    ----------
    field : the reflected irradiance field.
    lights : point lights with ``z = 0``; intensities scalar or RGB.
    policy : ``"clamp"`` or ``"zero"`` for lights outside the grid.
    dtype : ``np.float32`` or ``np.float64``, the arithmetic precision.

    Returns
    -------
    Relit with ``image`` ``(H, W, C)`` of ``dtype``.
    """
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"relight dtype must be float32 or float64, not {dtype}")
    weights, all_inside = sample_weights(field, lights, policy)
    h, w, c = field.shape
    image = np.zeros((h, w, c), dtype)
    term = np.empty((h, w, c), dtype)
    # Sum only the samples some light touches: each costs one streaming pass.
    for j, i in zip(*np.nonzero(np.any(weights != 0, axis=-1)), strict=True):
        np.multiply(field.samples[j, i], weights[j, i].astype(dtype), out=term, casting="unsafe")
        image += term
    coverage = np.full((h, w), all_inside or policy == "clamp")
    if field.mask is not None:
        coverage &= field.mask
    return Relit(image, coverage)


class NumpyRelighter:
    """The NumPy relighter behind the call signature the GL relighter shares.

    ``NumpyRelighter(field, dtype=...).relight(lights, policy=...) -> Relit``;
    ``rif.gl.relighter.GLRelighter`` takes the same ``relight`` arguments, so a test
    can swap one for the other.
    """

    def __init__(self, field: Field, *, dtype: type = np.float32) -> None:
        self.field = field
        self.dtype = np.dtype(dtype)

    def relight(self, lights: Sequence[Light], *, policy: str = "clamp") -> Relit:
        return relight(self.field, lights, policy=policy, dtype=self.dtype)
